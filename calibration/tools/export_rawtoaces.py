"""Camera sensitivities and training spectra from rawtoaces-data (Apache-2.0).

Reads the rawtoaces spectral JSON schema (header + spectral_data.index/data.main) and writes
one CSV per camera plus the 190 training reflectances, copying the licence text beside them.
"""

import json
import pathlib
import shutil

SOURCE = ("AcademySoftwareFoundation/rawtoaces-data, commit e9b8503c, file {} "
          "(Apache-2.0; LICENSE.rawtoaces beside the data)")
LICENCE = "Apache-2.0 (see calibration/data/LICENSE.rawtoaces)"


def _read(path):
    doc = json.loads(path.read_text())
    data = doc["spectral_data"]["data"]["main"]
    index = doc["spectral_data"]["index"]["main"]
    wavelengths = sorted(float(k) for k in data)
    by_wl = {float(k): v for k, v in data.items()}
    rows = [by_wl[w] for w in wavelengths]
    for w, row in zip(wavelengths, rows):
        if len(row) != len(index):
            raise SystemExit(f"{path}: {w} nm has {len(row)} values, index has {len(index)}")
    return doc["header"], index, wavelengths, rows


def export(t, rawtoaces_dir):
    rawtoaces_dir = pathlib.Path(rawtoaces_dir)
    if not (rawtoaces_dir / "camera").is_dir():
        raise SystemExit(f"{rawtoaces_dir}: no camera/ folder (pass --rawtoaces DIR)")
    t.DATA.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(rawtoaces_dir / "LICENSE", t.DATA / "LICENSE.rawtoaces")

    for path in sorted((rawtoaces_dir / "camera").glob("*.json")):
        header, index, wl, rows = _read(path)
        if [c.upper() for c in index] != ["R", "G", "B"]:
            raise SystemExit(f"{path}: channels {index}, expected R, G, B")
        name = f"{header['manufacturer']} {header['model']}"
        cols = [[r[k] for r in rows] for k in range(3)]
        text = t.by_wavelength(wl, cols, ["r", "g", "b"],
                               [f"{name} RGB spectral sensitivities (rawtoaces-data)"])
        t.write_table(f"cameras/{t.slug(name)}.csv", text, name,
                      SOURCE.format("camera/" + path.name),
                      "relative spectral sensitivity (" +
                      str(header.get("description", "")) + ")",
                      t.grid_text(wl), LICENCE, {"kind": "camera"})

    path = rawtoaces_dir / "training" / "training_spectral.json"
    header, index, wl, rows = _read(path)
    if len(index) != 190:
        raise SystemExit(f"{path}: {len(index)} spectra, expected 190")
    spectra = [[r[k] for r in rows] for k in range(len(index))]
    t.write_table("reflectances/rawtoaces_190.csv",
                  t.by_name(wl, spectra, index,
                            ["RAW-to-ACES 190-patch training reflectances"]),
                  "RAW-to-ACES 190 training patches",
                  SOURCE.format("training/training_spectral.json"),
                  "spectral reflectance factor, 0-1", t.grid_text(wl), LICENCE)
