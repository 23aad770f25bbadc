#!/usr/bin/env python3
"""Case "realrti": RealRTI item1 and item6 (../shared/data/realrti): fit on 9 lights that
resemble the booth, predict every other light, score against the captured JPEGs (PSNR on
8-bit codes, CIEDE2000) — `impasto predict` beside the per-pixel 6-coefficient PTM fitted on
the same 9 lights (ptm_peer.py, numpy).  Standard library only; the peer runs under BENCH_PY.
"""
import math
import pathlib
import shutil
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import benchlib as bl  # noqa: E402

ITEMS = ["item1", "item6"]


def read_lp(path):
    lines = path.read_text().split("\n")
    n = int(lines[0].split()[0])
    out = []
    for line in lines[1:n + 1]:
        p = line.split()
        x, y, z = (float(v) for v in p[1:4])
        r = math.sqrt(x * x + y * y + z * z)
        out.append((p[0], x / r, y / r, z / r))
    return out


def booth_like_lights(lights):
    """1-based indices of 9 lights resembling the booth (METHOD.md §2): the one nearest the
    camera axis, then for each azimuth 0°, 45°, ..., 315° the unused light minimising
    |Δazimuth| + |incidence − 45°| (degrees), among lights 25°..65° from the axis (the dome
    has no exact 45° ring).  Deterministic: ties go to the lower index."""
    inc = [math.degrees(math.acos(max(-1.0, min(1.0, z)))) for _, _, _, z in lights]
    az = [math.degrees(math.atan2(y, x)) % 360.0 for _, x, y, _ in lights]
    axis = min(range(len(lights)), key=lambda i: (inc[i], i))
    chosen = [axis]
    for k in range(8):
        target = 45.0 * k
        best = None
        for i in range(len(lights)):
            if i in chosen or not 25.0 <= inc[i] <= 65.0:
                continue
            d_az = abs((az[i] - target + 180.0) % 360.0 - 180.0)
            cost = d_az + abs(inc[i] - 45.0)
            if best is None or cost < best[0]:
                best = (cost, i)
        if best is not None:
            chosen.append(best[1])
    return [i + 1 for i in chosen], inc, az


def to_ppm(src_dir, names, dst, case):
    dst.mkdir(parents=True, exist_ok=True)
    for n in names:
        out = dst / (pathlib.Path(n).stem + ".ppm")
        if out.exists():
            continue
        r = subprocess.run(["oiiotool", str(src_dir / n), "-d", "uint8", "-o", str(out)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            case.skip(f"oiiotool could not convert {src_dir / n}: {r.stderr.strip()[:200]}")
            return False
    return True


def quick_subset(src, lights, rows, dst):
    """A folder with a dirs.lp of the given 1-based rows of `lights` (in that order) and
    symbolic links to their images: the same RTI stack, fewer lights."""
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    lines = [str(len(rows))]
    for i in rows:
        name, x, y, z = lights[i - 1]
        (dst / name).symlink_to((src / name).resolve())
        lines.append(f"{name} {x:.9g} {y:.9g} {z:.9g}")
    (dst / "dirs.lp").write_text("\n".join(lines) + "\n")
    return dst


def run(env, case):
    shared = env.shared_data()
    if shared is None or not (shared / "realrti").is_dir():
        case.skip("../shared/data/realrti is absent (data/README.md): RealRTI case not run")
        return
    if shutil.which("oiiotool") is None:
        case.skip("oiiotool (openimageio-tools) is missing: cannot decode the JPEGs for scoring")
        return
    have_py = env.py_has("numpy") and env.py_has("colour")
    if not have_py:
        case.skip("BENCH_PY lacks numpy/colour-science: PTM peer and scoring not run")
        return
    pred_help = bl.help_text([env.impasto, "predict"])
    if not pred_help:
        case.skip("`impasto predict` is not built yet (render's CLI): only the PTM peer is shown")
    case.say("Score: PSNR on 8-bit sRGB codes over all pixels and channels, mean over held-out "
             "images; ΔE00 per pixel (sRGB → XYZ → CIELAB, D65) averaged per image, then over "
             "images. s_per_MP per megapixel of the item, all held-out lights: for `impasto "
             "predict` the whole process (read, fit, predict, write); for the PTM peer its "
             "in-process read + fit + predict (no writing).")
    for item in ITEMS:
        src = shared / "realrti" / item
        lights = read_lp(src / "dirs.lp")
        fit, inc, az = booth_like_lights(lights)
        fit_s = ",".join(str(i) for i in fit)
        raw = env.raw / "realrti" / item
        held = [i for i in range(1, len(lights) + 1) if i not in fit]
        lp_dir = src
        if env.quick:
            # Quick: every 3rd held-out light is predicted and scored (a subset .lp beside
            # links to the same JPEGs); the fit lights are the same 9.
            held = held[::3]
            lp_dir = quick_subset(src, lights, fit + held, raw / "quick_lp")
            fit_s = ",".join(str(k) for k in range(1, len(fit) + 1))
        case.say(f"- {item}: fit lights (1-based .lp rows) {','.join(map(str, fit))} = " +
                 ", ".join(f"{lights[i - 1][0]} ({inc[i - 1]:.0f}°/{az[i - 1]:.0f}°)"
                           for i in fit) + f" (incidence/azimuth); {len(held)} of the other "
                 f"{len(lights) - len(fit)} are predicted" +
                 (" (quick: every 3rd)." if env.quick else "."))
        # Decoded once (cached in raw/): in quick mode only the lights used.
        if not to_ppm(src, [lights[i - 1][0] for i in sorted(fit + held)], raw / "ppm", case):
            continue
        pred_ppm = None
        w = h = None
        if pred_help:
            case.progress(f"{item}: impasto predict --fit {fit_s}")
            pdir = raw / "predicted"
            if pdir.exists():
                shutil.rmtree(pdir)
            cmd = [env.impasto, "predict", lp_dir, "--fit", fit_s, "--out", pdir]
            r = bl.run_timed(cmd, raw / "predict.log")
            if not r.ok() and "unknown camera" in r.stderr and "--camera" in pred_help:
                # Work-around: predict feeds the archive's camera label ("X (assumed ...)")
                # back to the camera loader; naming the assumed camera explicitly is the
                # same model (docs/renderer.md's default for stacks without spectral data).
                case.skip(f"impasto predict on {item} without --camera: {r.why()[:160]}; "
                          "retried with --camera 'Canon EOS 5D Mark II'")
                if pdir.exists():
                    shutil.rmtree(pdir)
                r = bl.run_timed(cmd + ["--camera", "Canon EOS 5D Mark II"], raw / "predict.log")
            if r.ok():
                pred_ppm = raw / "predicted_ppm"
                if pred_ppm.exists():
                    shutil.rmtree(pred_ppm)
                files = sorted(p.name for p in pdir.iterdir() if p.suffix.lower() in
                               (".png", ".jpg", ".tif", ".tiff"))
                if not to_ppm(pdir, files, pred_ppm, case):
                    pred_ppm = None
                predict_run = r
            else:
                case.skip(f"impasto predict on {item}: {r.why()}")
        case.progress(f"{item}: PTM peer (numpy) and scoring")
        js = raw / "scores.json"
        cmd = [env.py, env.here / "ptm_peer.py", raw / "ppm", lp_dir / "dirs.lp", "--fit", fit_s,
               "--json", js] + (["--predicted", pred_ppm] if pred_ppm else [])
        r = bl.run_timed(cmd, raw / "peer.log")
        doc = bl.load_json(js) if r.ok() else None
        if doc is None:
            case.skip(f"PTM peer on {item}: {r.why()}")
            continue
        w, h = doc["width"], doc["height"]
        mp = w * h / 1e6
        size = f"{w}x{h}"
        if doc.get("predict_error"):
            case.skip(f"{item}: {doc['predict_error']}")
        for method, m in doc["methods"].items():
            for metric, unit in (("psnr_mean_dB", "dB"), ("psnr_min_dB", "dB"),
                                 ("de00_mean", "dE00"), ("de00_worst_image", "dE00")):
                case.add(item, method, size, "captured", metric, m.get(metric), unit)
            if method == "impasto predict":
                case.add(item, method, size, "captured", "s_per_MP", predict_run.wall_s / mp,
                         "s/MP")
                if predict_run.max_rss_mib:
                    case.add(item, method, size, "captured", "peak_rss_MiB",
                             predict_run.max_rss_mib, "MiB")
            else:
                # The peer's fit+predict for all held-out lights, plus its share of reading.
                case.add(item, method, size, "captured", "s_per_MP",
                         (m["compute_s"] + doc["read_s"]) / mp, "s/MP")
        ours, ptm = doc["methods"].get("impasto predict"), doc["methods"].get(
            "PTM 6-coef (srgb, numpy)")
        if ours and ptm:
            loses = ours["psnr_mean_dB"] < ptm["psnr_mean_dB"] or ours["de00_mean"] > \
                ptm["de00_mean"]
            diag = (f"; predictions average code {ours.get('mean_code_predicted', 0):.0f} vs "
                    f"{ours.get('mean_code_captured', 0):.0f} captured, R/G/B spread "
                    f"{ours.get('rgb_spread_predicted', 0):.1f} vs "
                    f"{ours.get('rgb_spread_captured', 0):.1f} codes")
            case.say(f"  {item}: impasto predict {ours['psnr_mean_dB']:.1f} dB / ΔE00 "
                     f"{ours['de00_mean']:.2f} vs PTM {ptm['psnr_mean_dB']:.1f} dB / ΔE00 "
                     f"{ptm['de00_mean']:.2f}" + diag + (
                         " — the project LOSES here. A 5-number physical model cannot absorb "
                         "per-pixel effects (cast shadows, interreflection, the JPEG tone "
                         "curve) the way 6 coefficients per channel do; a gap this large "
                         "(see brightness/colour above) also points at the prediction path "
                         "for sRGB stacks without spectral data." if loses else
                         " — ours wins."))
        case.flush()


if __name__ == "__main__":
    bl.run_case("realrti", "RealRTI: fit on 9 booth-like lights, predict the others", run)
