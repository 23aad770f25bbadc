#!/usr/bin/env python3
"""The RealRTI peer and scorer (run under BENCH_PY: numpy + colour-science).

Fits the per-pixel 6-coefficient PTM of Malzbender, Gelb & Wolters ("Polynomial Texture
Maps", SIGGRAPH 2001, eq. 2: L(lu, lv) = a0 lu² + a1 lv² + a2 lu lv + a3 lu + a4 lv + a5,
with (lu, lv) the light direction's projection on the image plane) on the chosen fit lights,
predicts every held-out light, and scores it — and, when given, the images `impasto predict`
wrote — against the captured frames: PSNR on 8-bit sRGB codes and CIEDE2000 (colour-science's
delta_E, sRGB -> XYZ -> CIELAB under D65, the sRGB white) per image.

Two PTM variants, both what a researcher would write in numpy: fitted on the 8-bit sRGB
codes as classic PTM viewers do ("srgb"), and on linearised values ("linear").

Frames are binary PPM (P6, 8 bit) converted from the JPEGs by the case script (oiiotool), so
the peer needs no image library.
  ptm_peer.py PPM_DIR LP_FILE --fit 1,2,... --json OUT [--predicted DIR]
"""
import argparse
import json
import pathlib
import re
import sys
import time

import numpy as np


def read_ppm(path):
    data = pathlib.Path(path).read_bytes()
    # Header: "P6" width height maxval, whitespace separated, then one whitespace byte.
    m = re.match(rb"P6\s+(\d+)\s+(\d+)\s+(\d+)\s", data)
    if not m:
        raise ValueError(f"{path}: not a binary PPM (P6)")
    w, h, maxval = (int(g) for g in m.groups())
    dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
    img = np.frombuffer(data, dtype=dtype, offset=m.end(), count=w * h * 3)
    return img.reshape(h, w, 3).astype(np.float64) * (255.0 / maxval)


def read_lp(path):
    lines = pathlib.Path(path).read_text().split("\n")
    n = int(lines[0].split()[0])
    names, dirs = [], []
    for i, line in enumerate(lines[1:n + 1], start=2):
        p = line.split()
        if len(p) < 4:
            raise ValueError(f"{path}:{i}: expected 'name x y z'")
        names.append(p[0])
        d = np.array([float(x) for x in p[1:4]])
        dirs.append(d / np.linalg.norm(d))
    return names, np.array(dirs)


def srgb_decode(c):  # IEC 61966-2-1 piecewise curve, c in [0, 1]
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_encode(v):
    v = np.clip(v, 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)


def ptm_basis(d):
    lu, lv = d[..., 0], d[..., 1]
    return np.stack([lu * lu, lv * lv, lu * lv, lu, lv, np.ones_like(lu)], axis=-1)


def fit_predict(frames, fit_dirs, pred_dirs):
    """frames: (k, h, w, 3) values; returns predictions (m, h, w, 3).  Least squares through
    the pseudo-inverse of the k×6 design matrix, shared by every pixel (Malzbender eq. 2)."""
    a = ptm_basis(fit_dirs)                       # k × 6
    pinv = np.linalg.pinv(a)                      # 6 × k
    k, h, w, c = frames.shape
    coef = pinv @ frames.reshape(k, -1)           # 6 × (h w c)
    pred = ptm_basis(pred_dirs) @ coef            # m × (h w c)
    return pred.reshape(len(pred_dirs), h, w, c)


def score(pred_codes, true_codes, colour, key):
    """PSNR (dB) on 8-bit codes and mean CIEDE2000 of one image."""
    mse = float(np.mean((pred_codes - true_codes) ** 2))
    psnr = 10 * np.log10(255.0 ** 2 / max(mse, 1e-12))
    # The captured image's CIELAB is the same for every method scored against it: computed
    # once per image, `key` being its index in the .lp.
    if key not in _TRUE_LAB:
        _TRUE_LAB[key] = colour.XYZ_to_Lab(colour.sRGB_to_XYZ(true_codes / 255.0))
    lab = colour.XYZ_to_Lab(colour.sRGB_to_XYZ(pred_codes / 255.0))
    de = colour.delta_E(lab, _TRUE_LAB[key], method="CIE 2000")
    return psnr, float(np.mean(de))


_TRUE_LAB = {}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("ppm_dir")
    ap.add_argument("lp")
    ap.add_argument("--fit", required=True)
    ap.add_argument("--json", required=True)
    ap.add_argument("--predicted", help="directory of `impasto predict` images (PPM)")
    a = ap.parse_args()
    import colour  # noqa: E402 — imported here so --help works without the venv

    names, dirs = read_lp(a.lp)
    fit = [int(x) - 1 for x in a.fit.split(",")]
    held = [i for i in range(len(names)) if i not in fit]
    ppm = pathlib.Path(a.ppm_dir)
    t0 = time.perf_counter()
    codes = np.stack([read_ppm(ppm / (pathlib.Path(n).stem + ".ppm")) for n in names])
    t_read = time.perf_counter() - t0
    out = {"fit": [i + 1 for i in fit], "held_out": len(held), "width": codes.shape[2],
           "height": codes.shape[1], "read_s": t_read, "methods": {}}
    for variant in ("srgb", "linear"):
        t0 = time.perf_counter()
        vals = codes[fit] / 255.0
        if variant == "linear":
            vals = srgb_decode(vals)
        pred = fit_predict(vals, dirs[fit], dirs[held])
        if variant == "linear":
            pred = srgb_encode(pred)
        pred_codes = np.round(np.clip(pred, 0, 1) * 255.0)
        t_fit = time.perf_counter() - t0
        psnr, de = zip(*(score(pred_codes[j], codes[i], colour, i) for j, i in enumerate(held)))
        out["methods"][f"PTM 6-coef ({variant}, numpy)"] = {
            "compute_s": t_fit, "psnr_mean_dB": float(np.mean(psnr)),
            "psnr_min_dB": float(np.min(psnr)), "de00_mean": float(np.mean(de)),
            "de00_worst_image": float(np.max(de))}
    if a.predicted:
        pdir = pathlib.Path(a.predicted)
        psnr, de, missing, means_p, means_t = [], [], [], [], []
        for i in held:
            stem = pathlib.Path(names[i]).stem
            p = pdir / (stem + ".ppm")
            if not p.exists():
                missing.append(names[i])
                continue
            pc = read_ppm(p)
            if pc.shape != codes[i].shape:
                print(f"{p}: size {pc.shape} differs from the capture {codes[i].shape}",
                      file=sys.stderr)
                missing.append(names[i])
                continue
            means_p.append(pc.reshape(-1, 3).mean(0))
            means_t.append(codes[i].reshape(-1, 3).mean(0))
            s = score(np.round(pc), codes[i], colour, i)
            psnr.append(s[0])
            de.append(s[1])
        if psnr:
            out["methods"]["impasto predict"] = {
                "psnr_mean_dB": float(np.mean(psnr)), "psnr_min_dB": float(np.min(psnr)),
                "de00_mean": float(np.mean(de)), "de00_worst_image": float(np.max(de)),
                "scored": len(psnr), "missing": missing,
                # Diagnostics for the report: overall brightness and colour of the
                # predictions against the captures (mean 8-bit code; spread of the R, G, B
                # means — 0 means grey frames).
                "mean_code_predicted": float(np.mean(means_p)),
                "mean_code_captured": float(np.mean(means_t)),
                "rgb_spread_predicted": float(np.mean(np.ptp(np.array(means_p), axis=1))),
                "rgb_spread_captured": float(np.mean(np.ptp(np.array(means_t), axis=1)))}
        else:
            out["predict_error"] = f"no predicted image matched the held-out lights in {pdir}"
    tmp = pathlib.Path(a.json + ".tmp")
    tmp.write_text(json.dumps(out, indent=2))
    tmp.replace(a.json)


if __name__ == "__main__":
    main()
