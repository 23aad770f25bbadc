#!/usr/bin/env python3
"""Regenerates the spectral tables under calibration/data and the golden numbers the C++ tests
compare against.

Usage (from anywhere):
    python3 calibration/tools/export_tables.py [--rawtoaces DIR] [--no-venv]

The first run creates calibration/tools/.venv (git-ignored) and installs the pinned packages
below into it, then re-executes itself inside that venv, so the numbers never depend on
whatever colour-science happens to be installed on the machine.

Sources:
  * colour-science (BSD-3-Clause), pinned: CIE CMFs, illuminants, D-series S0/S1/S2,
    ColorChecker N Ohta, CIE 2017 colour evaluation samples, 'Nikon 5100 (NPL)' camera;
  * rawtoaces-data (Apache-2.0; default ../shared/data/rawtoaces beside the source tree):
    camera sensitivities and the 190 training spectra;
  * Sharma, Wu & Dalal (2005), Table 1: the 34 CIEDE2000 test pairs (typed from the paper).
Every CSV gets a sidecar NAME.csv.json: name, source, units, grid, licence, sha256.
"""

import argparse
import hashlib
import json
import os
import pathlib
import subprocess
import sys

PINNED = ["colour-science==0.4.7", "numpy==2.4.6"]
TOOLS = pathlib.Path(__file__).resolve().parent
ROOT = TOOLS.parent.parent
DATA = ROOT / "calibration" / "data"
VENV = TOOLS / ".venv"

COLOUR_SOURCE = "colour-science 0.4.7 (BSD-3-Clause), dataset '{}'; {}"
COLOUR_LICENCE = ("data published by its source (cite it, see 'source'); packaged by "
                  "colour-science under BSD-3-Clause")
CIE_15 = "CIE 15:2004 Colorimetry, 3rd ed. (ISBN 978-3-901906-33-6)"


def ensure_venv(args):
    """Re-executes this script inside the pinned venv unless already there."""
    if args.no_venv or pathlib.Path(sys.prefix).resolve() == VENV.resolve():
        return
    python = VENV / "bin" / "python"
    if not python.exists():
        subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
    subprocess.check_call([str(python), "-m", "pip", "install", "-q", *PINNED])
    os.execv(str(python), [str(python), __file__, "--no-venv", *sys.argv[1:]])


def fmt(v):
    # repr() of a float is the shortest string that parses back to the same double, so the
    # C++ side reads exactly the numbers colour-science holds.
    return repr(float(v))


def write_table(rel, text, name, source, units, grid, licence, extra=None):
    path = DATA / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    data = text.encode()
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    sidecar = {
        "name": name,
        "source": source,
        "units": units,
        "grid": grid,
        "licence": licence,
        "sha256": hashlib.sha256(data).hexdigest(),
        "generated_by": "calibration/tools/export_tables.py",
    }
    if extra:
        sidecar.update(extra)
    side = path.with_name(path.name + ".json")
    tmp = side.with_name(side.name + ".tmp")
    tmp.write_text(json.dumps(sidecar, indent=2, ensure_ascii=False) + "\n")
    tmp.replace(side)
    print(f"wrote {path.relative_to(ROOT)} ({len(data)} bytes)")


def by_wavelength(wavelengths, columns, names, comment=None):
    """Layout 1: wavelength_nm,<name1>,... one row per wavelength."""
    lines = [f"# {c}" for c in (comment or [])]
    lines.append(",".join(["wavelength_nm", *names]))
    for i, wl in enumerate(wavelengths):
        lines.append(",".join([fmt(wl), *[fmt(c[i]) for c in columns]]))
    return "\n".join(lines) + "\n"


def by_name(wavelengths, rows, names, comment=None):
    """Layout 2: name,<wl1>,... one row per spectrum."""
    lines = [f"# {c}" for c in (comment or [])]
    lines.append(",".join(["name", *[fmt(w) for w in wavelengths]]))
    for name, row in zip(names, rows):
        assert "," not in name, name
        lines.append(",".join([name, *[fmt(v) for v in row]]))
    return "\n".join(lines) + "\n"


def grid_text(wavelengths):
    step = wavelengths[1] - wavelengths[0]
    return f"{wavelengths[0]:g}-{wavelengths[-1]:g} nm / {step:g} nm"


def slug(text):
    out = "".join(ch.lower() if ch.isalnum() else "_" for ch in text)
    while "__" in out:
        out = out.replace("__", "_")
    return out.strip("_")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rawtoaces", type=pathlib.Path,
                        default=ROOT.parent / "shared" / "data" / "rawtoaces")
    parser.add_argument("--no-venv", action="store_true",
                        help="use the running interpreter (must hold the pinned packages)")
    args = parser.parse_args()
    ensure_venv(args)

    import warnings
    warnings.filterwarnings("ignore")
    import export_colour  # noqa: E402  (needs colour, which only the venv has)
    import export_rawtoaces  # noqa: E402
    import export_golden  # noqa: E402

    export_colour.export(sys.modules[__name__])
    export_rawtoaces.export(sys.modules[__name__], args.rawtoaces)
    export_golden.export(sys.modules[__name__])


if __name__ == "__main__":
    sys.path.insert(0, str(TOOLS))
    main()
