"""Golden numbers for host/spectral's tests, computed by colour-science (the outside reference).

Every quantity below is computed on the canonical grid 400-700 nm / 5 nm with the plain sum of
CIE 15:2004 §7.1 (colour's method="Integration"), i.e. exactly the integral the paper writes
(METHOD.md eqs 1, 19), so the C++ side must agree to rounding.  The exact calls are written
into each file's header comment.
"""

import colour
import numpy as np

SHAPE = colour.SpectralShape(400, 700, 5)
C2_CODATA_2018_M_K = 1.4387769e-2  # second radiation constant, CODATA 2018


def _derived(name):
    """The colourspace with both matrices derived from primaries + white (white -> 1,1,1)."""
    cs = colour.RGB_COLOURSPACES[name]
    return colour.RGB_Colourspace(f"{name} (derived)", cs.primaries, cs.whitepoint,
                                  cs.whitepoint_name, cctf_encoding=cs.cctf_encoding,
                                  cctf_decoding=cs.cctf_decoding,
                                  use_derived_matrix_RGB_to_XYZ=True,
                                  use_derived_matrix_XYZ_to_RGB=True)


def _mirrored_encode(linear):
    # The C++ API mirrors negative values (sign-preserving); colour's eotf_inverse_sRGB is
    # linear below 0, so apply it to |L| and restore the sign.
    return np.sign(linear) * colour.models.eotf_inverse_sRGB(np.abs(linear))


def _colorchecker(t, illuminant_name, observer="CIE 1931 2 Degree Standard Observer",
                  tag="2deg"):
    cmfs = colour.MSDS_CMFS[observer].copy().align(SHAPE)
    illuminant = colour.SDS_ILLUMINANTS[illuminant_name].copy().align(SHAPE)
    ones = colour.sd_ones(SHAPE)
    white = colour.sd_to_XYZ(ones, cmfs, illuminant, method="Integration") / 100
    white_xy = colour.XYZ_to_xy(white)
    srgb = _derived("sRGB")
    srgb_white = colour.xy_to_XYZ(srgb.whitepoint)
    cc = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    rows = []
    for name, sd in cc.items():
        xyz = colour.sd_to_XYZ(sd.copy().align(SHAPE), cmfs, illuminant,
                               method="Integration") / 100
        lab = colour.XYZ_to_Lab(xyz, white_xy)
        if illuminant_name == "D65":
            xyz_d65 = xyz
        else:
            xyz_d65 = colour.adaptation.chromatic_adaptation_VonKries(
                xyz, white, srgb_white, transform="Bradford")
        linear = colour.XYZ_to_RGB(xyz_d65, srgb, illuminant=None,
                                   chromatic_adaptation_transform=None)
        rows.append([name, *xyz, *lab, *linear, *_mirrored_encode(linear)])
    comment = [
        f"ColorChecker N Ohta under CIE {illuminant_name}, {observer}, 400-700 nm / 5 nm.",
        "shape = colour.SpectralShape(400, 700, 5); cmfs, illuminant, sd each .copy().align(shape)",
        "XYZ = colour.sd_to_XYZ(sd, cmfs, illuminant, method='Integration') / 100",
        "white = same for colour.sd_ones(shape); Lab = colour.XYZ_to_Lab(XYZ, XYZ_to_xy(white))",
        "lin = colour.XYZ_to_RGB(XYZ', sRGB with derived matrices, illuminant=None)",
        ("  XYZ' = XYZ under D65; under A: chromatic_adaptation_VonKries(XYZ, white, "
         "xy_to_XYZ((0.3127, 0.3290)), 'Bradford')"),
        "enc = sign(lin) * colour.models.eotf_inverse_sRGB(|lin|)",
        f"white XYZ = {white[0]!r} {white[1]!r} {white[2]!r}",
    ]
    lines = [f"# {c}" for c in comment]
    lines.append("name,X,Y,Z,L,a,b,R_lin,G_lin,B_lin,R_srgb,G_srgb,B_srgb")
    for r in rows:
        lines.append(",".join([r[0], *[t.fmt(v) for v in r[1:]]]))
    t.write_table(f"golden/colorchecker_{illuminant_name}_{tag}.csv", "\n".join(lines) + "\n",
                  f"ColorChecker golden values under {illuminant_name}, {observer}",
                  "computed by " + t.COLOUR_SOURCE.format("ColorChecker N Ohta", "see header"),
                  "XYZ (white Y = 1), CIELAB, linear and encoded sRGB", "400-700 nm / 5 nm",
                  t.COLOUR_LICENCE)


def _sprague(t, start, end):
    # A 10 nm table (the ColorChecker subsampled) and colour's Sprague (1880) interpolation of
    # it at the canonical wavelengths (CIE 167:2005 boundary extension included).
    cc = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    names = list(cc.keys())
    wl10 = np.arange(start, end + 1, 10.0)
    src = [cc[n][wl10] for n in names]
    wl5 = np.arange(400, 701, 5.0)
    out = [colour.SpragueInterpolator(wl10, s)(wl5) for s in src]
    tag = f"{int(start)}_{int(end)}_10"
    t.write_table(f"golden/sprague_source_{tag}.csv",
                  t.by_name(wl10, src, names, [f"ColorChecker N Ohta sampled at {start:g}-"
                                               f"{end:g} nm / 10 nm: cc[name][wavelengths]"]),
                  f"Sprague source {tag}", t.COLOUR_SOURCE.format("ColorChecker N Ohta", ""),
                  "spectral reflectance factor", t.grid_text(wl10), t.COLOUR_LICENCE)
    t.write_table(f"golden/sprague_expected_{tag}.csv",
                  t.by_name(wl5, out, names, [
                      "colour.SpragueInterpolator(wl10, values)(np.arange(400, 701, 5))"]),
                  f"Sprague expected {tag}",
                  "computed by " + t.COLOUR_SOURCE.format("SpragueInterpolator", "CIE 167:2005"),
                  "spectral reflectance factor", "400-700 nm / 5 nm", t.COLOUR_LICENCE)


def _matrices(t):
    ccs = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]
    lines = ["# 3x3 matrices, row-major.  Whites: colour.xy_to_XYZ(CCS_ILLUMINANTS[2 deg][name]).",
             "# adapt: colour.adaptation.matrix_chromatic_adaptation_VonKries(src, dst, cat)",
             "# rgb: RGB_Colourspace(primaries, whitepoint, derived matrices).matrix_XYZ_to_RGB",
             "name,m00,m01,m02,m10,m11,m12,m20,m21,m22"]
    for cat in ("Bradford", "CAT16"):
        for src, dst in (("A", "D65"), ("D50", "D65"), ("D65", "D50")):
            m = colour.adaptation.matrix_chromatic_adaptation_VonKries(
                colour.xy_to_XYZ(ccs[src]), colour.xy_to_XYZ(ccs[dst]), cat)
            lines.append(",".join([f"{cat}:{src}->{dst}", *[t.fmt(v) for v in m.ravel()]]))
    for name, tag in (("sRGB", "srgb"), ("Display P3", "display_p3")):
        m = _derived(name).matrix_XYZ_to_RGB
        lines.append(",".join([f"xyz_to_rgb:{tag}", *[t.fmt(v) for v in m.ravel()]]))
    lines.append("# whites (x, y) used above: " + "; ".join(
        f"{k} {ccs[k][0]!r} {ccs[k][1]!r}" for k in ("A", "D50", "D65")))
    t.write_table("golden/matrices.csv", "\n".join(lines) + "\n", "Adaptation and RGB matrices",
                  "computed by " + t.COLOUR_SOURCE.format("CHROMATIC_ADAPTATION_TRANSFORMS",
                                                          "Bradford (Lam 1985), CAT16 (Li et "
                                                          "al. 2017)"),
                  "dimensionless", "n/a", t.COLOUR_LICENCE)


def _illuminants(t):
    wl = np.arange(400, 701, 5.0)
    names, rows = [], []
    for cct in (2856.0, 5000.0, 6500.0):
        sd = colour.sd_blackbody(cct, SHAPE, c2=C2_CODATA_2018_M_K)
        rows.append(sd.values / sd[560.0])
        names.append(f"planck_{cct:g}K")
    for cct in (4000.0, 5003.0, 6504.0, 10000.0, 25000.0):
        xy = colour.temperature.CCT_to_xy_CIE_D(cct)
        sd = colour.sd_CIE_illuminant_D_series(xy, M1_M2_rounding=True)
        rows.append(sd.copy().align(SHAPE).values)
        names.append(f"daylight_{cct:g}K")
    t.write_table("golden/cct_illuminants.csv", t.by_name(wl, rows, names, [
        "planck: sd_blackbody(T, shape, c2=1.4387769e-2), divided by its value at 560 nm",
        "daylight: sd_CIE_illuminant_D_series(CCT_to_xy_CIE_D(T), M1_M2_rounding=True)"]),
        "Planck and CIE daylight from CCT",
        "computed by " + t.COLOUR_SOURCE.format("sd_blackbody, sd_CIE_illuminant_D_series",
                                                t.CIE_15 + " §3.1"),
        "relative spectral power (Planck 1 at 560 nm; daylight 100 at 560 nm)",
        "400-700 nm / 5 nm", t.COLOUR_LICENCE)


SHARMA_2005_TABLE_1 = [  # L1, a1, b1, L2, a2, b2, dE00 (Sharma, Wu & Dalal 2005, Table 1)
    (50.0000, 2.6772, -79.7751, 50.0000, 0.0000, -82.7485, 2.0425),
    (50.0000, 3.1571, -77.2803, 50.0000, 0.0000, -82.7485, 2.8615),
    (50.0000, 2.8361, -74.0200, 50.0000, 0.0000, -82.7485, 3.4412),
    (50.0000, -1.3802, -84.2814, 50.0000, 0.0000, -82.7485, 1.0000),
    (50.0000, -1.1848, -84.8006, 50.0000, 0.0000, -82.7485, 1.0000),
    (50.0000, -0.9009, -85.5211, 50.0000, 0.0000, -82.7485, 1.0000),
    (50.0000, 0.0000, 0.0000, 50.0000, -1.0000, 2.0000, 2.3669),
    (50.0000, -1.0000, 2.0000, 50.0000, 0.0000, 0.0000, 2.3669),
    (50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0009, 7.1792),
    (50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0010, 7.1792),
    (50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0011, 7.2195),
    (50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0012, 7.2195),
    (50.0000, -0.0010, 2.4900, 50.0000, 0.0009, -2.4900, 4.8045),
    (50.0000, -0.0010, 2.4900, 50.0000, 0.0010, -2.4900, 4.8045),
    (50.0000, -0.0010, 2.4900, 50.0000, 0.0011, -2.4900, 4.7461),
    (50.0000, 2.5000, 0.0000, 50.0000, 0.0000, -2.5000, 4.3065),
    (50.0000, 2.5000, 0.0000, 73.0000, 25.0000, -18.0000, 27.1492),
    (50.0000, 2.5000, 0.0000, 61.0000, -5.0000, 29.0000, 22.8977),
    (50.0000, 2.5000, 0.0000, 56.0000, -27.0000, -3.0000, 31.9030),
    (50.0000, 2.5000, 0.0000, 58.0000, 24.0000, 15.0000, 19.4535),
    (50.0000, 2.5000, 0.0000, 50.0000, 3.1736, 0.5854, 1.0000),
    (50.0000, 2.5000, 0.0000, 50.0000, 3.2972, 0.0000, 1.0000),
    (50.0000, 2.5000, 0.0000, 50.0000, 1.8634, 0.5757, 1.0000),
    (50.0000, 2.5000, 0.0000, 50.0000, 3.2592, 0.3350, 1.0000),
    (60.2574, -34.0099, 36.2677, 60.4626, -34.1751, 39.4387, 1.2644),
    (63.0109, -31.0961, -5.8663, 62.8187, -29.7946, -4.0864, 1.2630),
    (61.2901, 3.7196, -5.3901, 61.4292, 2.2480, -4.9620, 1.8731),
    (35.0831, -44.1164, 3.7933, 35.0232, -40.0716, 1.5901, 1.8645),
    (22.7233, 20.0904, -46.6940, 23.0331, 14.9730, -42.5619, 2.0373),
    (36.4612, 47.8580, 18.3852, 36.2715, 50.5065, 21.2231, 1.4146),
    (90.8027, -2.0831, 1.4410, 91.1528, -1.6435, 0.0447, 1.4441),
    (90.9257, -0.5406, -0.9208, 88.6381, -0.8985, -0.7239, 1.5381),
    (6.7747, -0.2908, -2.4247, 5.8714, -0.0985, -2.2286, 0.6377),
    (2.0776, 0.0795, -1.1350, 0.9033, -0.0636, -0.5514, 0.9082),
]


def _sharma(t):
    assert len(SHARMA_2005_TABLE_1) == 34
    lines = ["# Sharma, G., Wu, W., Dalal, E. N. (2005). The CIEDE2000 color-difference formula:",
             "# implementation notes, supplementary test data, and mathematical observations.",
             "# Color Res. Appl. 30(1), 21-30, Table 1 (kL = kC = kH = 1; dE00 to 4 decimals).",
             "pair,L1,a1,b1,L2,a2,b2,dE00"]
    for i, row in enumerate(SHARMA_2005_TABLE_1, 1):
        lines.append(",".join([str(i), *[f"{v:.4f}" for v in row]]))
    t.write_table("golden/ciede2000_sharma2005.csv", "\n".join(lines) + "\n",
                  "CIEDE2000 test pairs", "Sharma, Wu & Dalal (2005), Color Res. Appl. 30(1) "
                  "21-30, Table 1", "CIELAB and CIEDE2000", "n/a",
                  "factual data from a published paper, cited")


def export(t):
    _colorchecker(t, "D65")
    _colorchecker(t, "A")
    _colorchecker(t, "D65", "CIE 1964 10 Degree Standard Observer", "10deg")
    _sprague(t, 380.0, 730.0)
    _sprague(t, 400.0, 720.0)
    _matrices(t)
    _illuminants(t)
    _sharma(t)
