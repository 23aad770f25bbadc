"""Tables taken from colour-science's datasets (run through export_tables.py, never alone)."""

import colour
import numpy as np


def _sd_columns(sds):
    wl = sds[0].wavelengths
    for sd in sds:
        assert np.array_equal(sd.wavelengths, wl), sd.name
    return wl, [sd.values for sd in sds]


def export(t):
    src = t.COLOUR_SOURCE
    lic = t.COLOUR_LICENCE

    # Colour-matching functions, as published: 360-830 nm at 1 nm (CIE 15:2004 Tables T.4, T.5;
    # CIE 018:2019 for the 1 nm digits).
    for key, rel, name in [
        ("CIE 1931 2 Degree Standard Observer", "cmfs/cie1931_2deg.csv", "CIE 1931 2°"),
        ("CIE 1964 10 Degree Standard Observer", "cmfs/cie1964_10deg.csv", "CIE 1964 10°"),
    ]:
        cmfs = colour.MSDS_CMFS[key]
        wl = cmfs.wavelengths
        text = t.by_wavelength(wl, [cmfs.values[:, k] for k in range(3)],
                               ["x_bar", "y_bar", "z_bar"],
                               [f"{name} standard observer colour-matching functions"])
        t.write_table(rel, text, name + " standard observer",
                      src.format(key, t.CIE_15 + " Tables T.4/T.5; CIE 018:2019"),
                      "dimensionless tristimulus values per unit radiant power",
                      t.grid_text(wl), lic)

    ill = colour.SDS_ILLUMINANTS
    for key, note in [("A", "CIE S 014-2/ISO 11664-2, Planckian at 2856 K"),
                      ("D50", t.CIE_15 + " §3.1 (daylight at 5003 K, as tabulated by colour-science)"),
                      ("D65", "CIE S 014-2/ISO 11664-2; " + t.CIE_15 + " Table T.1")]:
        wl, cols = _sd_columns([ill[key]])
        text = t.by_wavelength(wl, cols, [key], [f"CIE illuminant {key}"])
        t.write_table(f"illuminants/{key}.csv", text, f"CIE illuminant {key}",
                      src.format(key, note), "relative spectral power, 100 at 560 nm",
                      t.grid_text(wl), lic)

    fl = [f"FL{i}" for i in range(1, 13)]
    wl, cols = _sd_columns([ill[k] for k in fl])
    t.write_table("illuminants/FL.csv",
                  t.by_wavelength(wl, cols, fl, ["CIE fluorescent illuminants FL1-FL12"]),
                  "CIE illuminants FL1-FL12", src.format("FL1..FL12", t.CIE_15 + " Table T.6"),
                  "relative spectral power (CIE's scale, not normalised at 560 nm)", t.grid_text(wl), lic)

    led = ["LED-B1", "LED-B2", "LED-B3", "LED-B4", "LED-B5", "LED-BH1", "LED-RGB1",
           "LED-V1", "LED-V2"]
    wl, cols = _sd_columns([ill[k] for k in led])
    t.write_table("illuminants/LED.csv",
                  t.by_wavelength(wl, cols, led, ["CIE LED illuminant series"]),
                  "CIE LED illuminants", src.format(
                      "LED-B1..LED-V2", "CIE 15:2018 Colorimetry, 4th ed., LED illuminant series"),
                  "relative spectral power (CIE's scale, not normalised at 560 nm)", t.grid_text(wl), lic)

    basis = colour.colorimetry.SDS_BASIS_FUNCTIONS_CIE_ILLUMINANT_D_SERIES
    wl, cols = _sd_columns([basis[k] for k in ("S0", "S1", "S2")])
    t.write_table("illuminants/D_series_basis.csv",
                  t.by_wavelength(wl, cols, ["S0", "S1", "S2"],
                                  ["CIE daylight basis functions S0, S1, S2"]),
                  "CIE daylight basis S0 S1 S2",
                  src.format("SDS_BASIS_FUNCTIONS_CIE_ILLUMINANT_D_SERIES",
                             t.CIE_15 + " Table T.2 (10 nm; 5 nm by linear interpolation as "
                             "CIE 15:2004 §3.1 prescribes)"),
                  "relative spectral power", t.grid_text(wl), lic)

    # Reflectance sets, one row per sample.
    cc = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    names = list(cc.keys())
    wl = cc[names[0]].wavelengths
    t.write_table("reflectances/colorchecker_ohta.csv",
                  t.by_name(wl, [cc[n].values for n in names], names,
                            ["ColorChecker Classic, 24 patches, measured by N. Ohta"]),
                  "ColorChecker N Ohta",
                  src.format("ColorChecker N Ohta", "Ohta, N. (1997), The basis of color "
                             "reproduction engineering; via colour-science"),
                  "spectral reflectance factor, 0-1", t.grid_text(wl), lic)

    tcs = colour.quality.cfi2017.load_TCS_CIE2017(colour.SpectralShape(380, 780, 5))
    labels = [f"CES{i + 1:02d}" for i in range(tcs.values.shape[1])]
    assert len(labels) == 99, len(labels)
    t.write_table("reflectances/cie2017_99.csv",
                  t.by_name(tcs.wavelengths, tcs.values.T, labels,
                            ["CIE 2017 colour fidelity index: 99 colour evaluation samples"]),
                  "CIE 2017 colour evaluation samples",
                  src.format("tcs_cfi2017_5_nm", "CIE 224:2017 Colour fidelity index for "
                             "accurate scientific use"),
                  "spectral reflectance factor, 0-1", t.grid_text(tcs.wavelengths), lic)

    npl = colour.characterisation.MSDS_CAMERA_SENSITIVITIES["Nikon 5100 (NPL)"]
    wl = npl.wavelengths
    t.write_table("cameras/nikon_5100_npl.csv",
                  t.by_wavelength(wl, [npl.values[:, k] for k in range(3)], ["r", "g", "b"],
                                  ["Nikon D5100 sensitivities measured by NPL"]),
                  "Nikon 5100 (NPL)",
                  src.format("Nikon 5100 (NPL)", "Darrodi, M. M. et al. (2015), Reference "
                             "data set for camera spectral sensitivity estimation, JOSA A "
                             "32(3) 381-391"),
                  "relative spectral sensitivity", t.grid_text(wl), lic,
                  {"kind": "camera"})
