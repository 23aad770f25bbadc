#!/usr/bin/env python3
"""Peers for the spectral-recovery case of the benchmark: colour-science's reflectance
recovery methods (Otsu 2018, Jakob 2019, Mallett 2019), run on the same reflectance sets the
booth's 3-basis estimate is measured on.

Protocol (stated in the report): each method is given the sample's TRUE CIE XYZ under the
capture illuminant A (2° observer) — information a camera does not deliver, which flatters
these methods next to ours, which sees only camera RGB.  Otsu 2018 and Jakob 2019 take the
illuminant A as their reference; Mallett 2019 recovers from linear sRGB, so it is given the
XYZ adapted A -> D65 with Bradford and converted to linear sRGB.  The recovered spectra are
written on 400-700 nm / 5 nm; the C++ benchmark evaluates every method with one ΔE00 code.

Usage: spectral_recovery_cs.py DATA_DIR OUT_DIR   (run inside a venv holding colour-science)
"""
import csv
import pathlib
import sys
import time

import numpy as np
import colour

WAVELENGTHS = np.arange(400, 701, 5)
SETS = {"colorchecker": "reflectances/colorchecker_ohta.csv",
        "cie2017": "reflectances/cie2017_99.csv"}


def read_set(path):
    names, rows, wl = [], [], None
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            cells = line.rstrip("\n").split(",")
            if cells[0] == "name":
                wl = np.array([float(c) for c in cells[1:]])
                continue
            names.append(cells[0])
            rows.append([float(c) for c in cells[1:]])
    return names, wl, np.array(rows)


def to_canonical(sd):
    sd = sd.copy().align(colour.SpectralShape(400, 700, 5))
    return np.array([sd[w] for w in WAVELENGTHS])


def main():
    data_dir, out_dir = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    # --quick: Jakob 2019 (an optimisation per sample, ~1-2 s each) on every 3rd ColorChecker
    # patch and every 12th CIE 2017 sample (8 + 9 of 123); the C++ scorer matches by name.
    quick = "--quick" in sys.argv[3:]
    quick_step = {"colorchecker": 3, "cie2017": 12}
    out_dir.mkdir(parents=True, exist_ok=True)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    ill_a = colour.SDS_ILLUMINANTS["A"]
    white_a = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["A"]
    white_d65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    timing_rows = []
    for set_name, rel in SETS.items():
        names, wl, refl = read_set(data_dir / rel)
        xyz_a = []
        for r in refl:
            sd = colour.SpectralDistribution(dict(zip(wl, r)))
            xyz_a.append(colour.sd_to_XYZ(sd, cmfs, ill_a) / 100.0)
        xyz_a = np.array(xyz_a)
        methods = {
            "otsu2018": lambda xyz: colour.recovery.XYZ_to_sd_Otsu2018(
                xyz, cmfs=cmfs, illuminant=ill_a),
            "jakob2019": lambda xyz: colour.recovery.XYZ_to_sd_Jakob2019(
                xyz, cmfs=cmfs, illuminant=ill_a),
            "mallett2019": lambda xyz: colour.recovery.RGB_to_sd_Mallett2019(
                colour.XYZ_to_RGB(
                    colour.chromatic_adaptation(xyz, colour.xy_to_XYZ(white_a),
                                                colour.xy_to_XYZ(white_d65),
                                                method="Von Kries", transform="Bradford"),
                    colour.RGB_COLOURSPACES["sRGB"], illuminant=white_d65,
                    apply_cctf_encoding=False)),
        }
        for method, fn in methods.items():
            keep = list(range(len(names)))
            if quick and method == "jakob2019":
                keep = keep[::quick_step[set_name]]
                print(f"bench: --quick runs {method} on {len(keep)} of {len(names)} {set_name} "
                      "samples", flush=True)
            spectra = []
            t0 = time.perf_counter()
            for i in keep:
                spectra.append(to_canonical(fn(xyz_a[i])))
            seconds = time.perf_counter() - t0
            out = out_dir / f"cs_{method}_{set_name}.csv"
            with open(out, "w", newline="") as f:
                w = csv.writer(f)
                f.write(f"# {method} recovered from true XYZ under A (colour-science "
                        f"{colour.__version__})\n")
                w.writerow(["name"] + [f"{x:.1f}" for x in WAVELENGTHS])
                for i, s in zip(keep, spectra):
                    w.writerow([names[i]] + [f"{v:.8g}" for v in s])
            timing_rows.append((method, set_name, len(keep), seconds))
            print(f"bench: colour-science {method} on {set_name}: {len(keep)} samples, "
                  f"{seconds / len(keep) * 1e3:.2f} ms/sample", flush=True)
    with open(out_dir / "cs_timing.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "set", "samples", "seconds"])
        w.writerows(timing_rows)


if __name__ == "__main__":
    main()
