#!/usr/bin/env python3
"""Case "diligent": DiLiGenT ball and cat (../shared/data/diligent) with all 96 lights and
with the 9-light booth subset (data/README.md), `impasto reconstruct --method
none|paper|robust` (+ each improvement the CLI offers): mean and median
angular error, beside the published figures of data/README.md as rows marked "published"
(never our measurement).  Standard library only; the peer runs under BENCH_PY.
"""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import benchlib as bl  # noqa: E402
import estimator_metrics as em  # noqa: E402

OBJECTS = {"ball": "ballPNG", "cat": "catPNG"}
BOOTH_9 = "52,92,80,56,32,44,25,49,73"  # data/README.md: one near the axis, ring at ~35°
LIGHT_SETS = [("9 lights", BOOTH_9), ("96 lights", None)]

# data/README.md, "Published mean angular errors" (96 lights, Shi et al. CVPR 2016 and
# later papers) and the 9-light figures measured by others on this subset with the
# ISTI-CNR relight tool; (object, lights, method, mean_deg, median_deg or None).
PUBLISHED = [
    ("ball", "96 lights", "published: least squares", 4.10, None),
    ("cat", "96 lights", "published: least squares", 8.41, None),
    ("ball", "96 lights", "published: ST14 (best classical)", 1.74, None),
    ("cat", "96 lights", "published: ST14 (best classical)", 6.12, None),
    ("ball", "96 lights", "published: PS-FCN", 2.82, None),
    ("cat", "96 lights", "published: PS-FCN", 6.16, None),
    ("ball", "96 lights", "published: CNN-PS", 2.2, None),
    ("cat", "96 lights", "published: CNN-PS", 4.6, None),
    ("ball", "96 lights", "published: relight robust", 2.16, 2.15),
    ("cat", "96 lights", "published: relight robust", 6.79, 5.76),
    ("ball", "9 lights", "published: least squares", 4.19, None),
    ("cat", "9 lights", "published: least squares", 8.85, None),
    ("ball", "9 lights", "published: paper rule", 2.97, None),
    ("cat", "9 lights", "published: paper rule", 9.27, None),
    ("ball", "9 lights", "published: relight robust", 2.41, 2.38),
    ("cat", "9 lights", "published: relight robust", 7.44, 5.77),
]


def run(env, case):
    shared = env.shared_data()
    if shared is None or not (shared / "diligent").is_dir():
        case.skip("../shared/data/diligent is absent (data/README.md): DiLiGenT case not run")
        return
    for obj, lights, method, mean, med in PUBLISHED:
        case.add(obj, method, lights, "real", "normal_mean_deg", mean, "deg")
        if med is not None:
            case.add(obj, method, lights, "real", "normal_median_deg", med, "deg")
    rec_help = bl.help_text([env.impasto, "reconstruct"])
    eval_help = bl.help_text([env.impasto, "evaluate"])
    if not rec_help or not eval_help:
        case.skip("`impasto reconstruct`/`evaluate` are not built yet: only published rows")
        return
    variants = em.variants(rec_help)
    case.skip("numpy peer on DiLiGenT: host/estimator/bench/numpy_reference.py reads manifest "
              "stacks with TIFF frames, not DiLiGenT's PNG folders, so it is compared in the "
              "estimator case only")
    raw = env.raw / "diligent"
    for obj, folder in OBJECTS.items():
        src = shared / "diligent" / folder
        truth = src / "Normal_gt.mat"
        mp = mask_megapixels(src)
        for lights, subset in LIGHT_SETS:
            # Quick: 96 lights with the 3 methods the issue names only.
            for name, args in (variants[:3] if env.quick and subset is None else variants):
                case.progress(f"{obj} {lights} {name}")
                out = raw / f"{obj}_{lights.split()[0]}_{em.slug(name)}"
                out.mkdir(parents=True, exist_ok=True)
                archive, report = out / "normals.exr", out / "report.json"
                cmd = [env.impasto, "reconstruct", src, "-o", archive, "--report", report]
                cmd += args + (["--lights", subset] if subset else [])
                if "--overwrite" in rec_help:
                    cmd.append("--overwrite")
                r = bl.run_timed(cmd, out / "reconstruct.log")
                if not r.ok():
                    case.skip(f"reconstruct {obj} {lights} {name}: {r.why()}")
                    continue
                em.add_time_rows(case, obj, name, lights, "real", mp, r, report)
                errs = em.evaluate(env, eval_help, archive, truth, out)
                if errs is None:
                    case.skip(f"evaluate {obj} {lights} {name}: see {out}/evaluate.log")
                    continue
                for metric, (value, unit) in errs.items():
                    case.add(obj, name, lights, "real", metric, value, unit)
            case.flush()
    improvements(env, case, shared / "diligent")
    sentences(case)


def improvements(env, case, root):
    """Each improvement on its own, 9 lights: the estimator's accuracy bench runs variants
    the CLI does not expose (paper + min-kept/condition re-admission, residual rejection
    only) in-process, without the specular fit."""
    exe = env.build / "bench" / "impasto_accuracy_bench"
    if not exe.exists():
        case.skip("impasto_accuracy_bench (host/estimator/accuracy_bench.cpp) is not built: "
                  "the per-improvement variants are not shown")
        return
    case.progress("per-improvement variants (impasto_accuracy_bench, 9 lights)")
    r = bl.run_timed([exe, "--diligent", root], env.raw / "accuracy_bench.log")
    i = r.stdout.find("{")
    doc = None
    if r.ok() and i >= 0:
        import json
        try:
            doc = json.loads(r.stdout[i:])
        except ValueError:
            doc = None
    if not isinstance(doc, dict) or not isinstance(doc.get("diligent_9_lights"), dict):
        case.skip(f"impasto_accuracy_bench: {r.why() if not r.ok() else 'no JSON'}")
        return
    for obj, folder in OBJECTS.items():
        for variant, m in (doc["diligent_9_lights"].get(folder) or {}).items():
            if not isinstance(m, dict) or "mean_deg" not in m:
                continue
            method = f"variant: {variant}"
            for k, metric in (("mean_deg", "normal_mean_deg"), ("median_deg", "normal_median_deg"),
                              ("p95_deg", "normal_p95_deg"), ("flagged_fraction",
                                                              "flagged_fraction")):
                case.add(obj, method, "9 lights", "real", metric, m.get(k),
                         "1" if k == "flagged_fraction" else "deg")


def mask_megapixels(src):
    """Megapixels of the cropped frames (the whole image is processed), from the PNG header."""
    png = (src / "001.png").read_bytes()[:32]
    # IHDR is the first chunk: width and height big-endian at bytes 16..24 (PNG spec §11.2.2).
    w, h = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    return w * h / 1e6


def sentences(case):
    for obj in OBJECTS:
        for lights, _ in LIGHT_SETS:
            g = lambda m, k: case.value(obj, m, k, lights, "real")  # noqa: E731
            rob = (g("robust (default)", "normal_mean_deg"),
                   g("robust (default)", "normal_median_deg"))
            pap = (g("paper (w1=1.2,w2=0.1)", "normal_mean_deg"),
                   g("paper (w1=1.2,w2=0.1)", "normal_median_deg"))
            ls = (g("none (least squares)", "normal_mean_deg"),
                  g("none (least squares)", "normal_median_deg"))
            rel = (g("published: relight robust", "normal_mean_deg"),
                   g("published: relight robust", "normal_median_deg"))
            if rob[0] is None:
                continue
            case.say(f"- {obj} {lights}: mean/median robust {bl.fmt(rob[0])}°/{bl.fmt(rob[1])}°, "
                     f"paper {bl.fmt(pap[0])}°/{bl.fmt(pap[1])}°, least squares "
                     f"{bl.fmt(ls[0])}°/{bl.fmt(ls[1])}°; published relight "
                     f"{bl.fmt(rel[0])}°/{bl.fmt(rel[1])}°.")
            if rel[0] is not None and rob[0] > rel[0]:
                case.say(f"  the project LOSES to relight's robust solver on {obj} {lights} "
                         f"(mean {bl.fmt(rob[0])}° vs {bl.fmt(rel[0])}°).")


if __name__ == "__main__":
    bl.run_case("diligent", "DiLiGenT ball and cat: real objects with measured normals", run)
