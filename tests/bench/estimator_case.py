#!/usr/bin/env python3
"""Case "estimator": the virtual painting (`impasto simulate`) at several noise levels and
sizes, every method variant of `impasto reconstruct`, errors from `impasto evaluate`, time
per stage (--report), s/MP and peak memory (GNU time), beside the numpy peer
(host/estimator/bench/numpy_reference.py) on the same stacks.  Standard library only; the
peer runs under BENCH_PY.
"""
import pathlib
import re
import shutil
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import benchlib as bl  # noqa: E402
import estimator_metrics as em  # noqa: E402

# Quick: 0.25 and 1 MP, two noise levels on the small one.  Full: 3 sizes up to 6000×4000
# (24 MP, the largest) × 3 noise levels.
QUICK_GRID = [((500, 500), "low"), ((500, 500), "realistic"), ((1000, 1000), "realistic")]
FULL_GRID = [((w, h), n) for (w, h) in ((1000, 1000), (2000, 1500), (6000, 4000))
             for n in ("low", "realistic", "high")]


def simulate(env, case, w, h, noise):
    """The stack for (size, noise), cached under raw/stacks: simulating is not what is timed,
    and the seed is fixed, so a cached stack is the same bytes."""
    d = env.raw / "stacks" / f"sim_{w}x{h}_{noise}"
    if (d / "manifest.json").exists() and (d / "truth").is_dir():
        return d
    if d.exists():
        shutil.rmtree(d)
    case.progress(f"simulating {w}x{h} noise={noise}")
    r = bl.run_timed([env.impasto, "simulate", "--out", d, "--size", f"{w}x{h}", "--noise",
                      noise, "--seed", "1", "--clean", "no"], env.raw / f"sim_{w}x{h}_{noise}.log")
    if not r.ok():
        case.skip(f"impasto simulate {w}x{h} {noise}: {r.why()}")
        return None
    return d


def main():
    env = bl.Env()
    case = bl.Case(env, "estimator", "Estimator on the virtual painting (simulated, with truth)")
    try:
        microbench(env, case)
        run(env, case)
    finally:
        case.flush()


def run(env, case):
    raw = env.raw / "estimator"
    raw.mkdir(parents=True, exist_ok=True)
    rec_help = bl.help_text([env.impasto, "reconstruct"])
    eval_help = bl.help_text([env.impasto, "evaluate"])
    sim_help = bl.help_text([env.impasto, "simulate"])
    if not sim_help:
        case.skip("`impasto simulate` is not built (host/sim, host/cli)")
        return
    if not rec_help or not eval_help:
        case.skip("`impasto reconstruct`/`evaluate` are not built yet (normals' CLI)")
        return
    variants = em.variants(rec_help)
    grid = QUICK_GRID if env.quick else FULL_GRID
    for (w, h), noise in grid:
        mp = w * h / 1e6
        size = f"{w}x{h}"
        stack = simulate(env, case, w, h, noise)
        if stack is None:
            continue
        # Quick: the improvements only on the small stacks (the 1 MP stack: the 3 methods).
        for name, args in (variants[:3] if env.quick and mp > 0.3 else variants):
            case.progress(f"{size} noise={noise} {name}")
            out = raw / f"{size}_{noise}_{em.slug(name)}"
            out.mkdir(exist_ok=True)
            archive, report = out / "painting.exr", out / "report.json"
            cmd = [env.impasto, "reconstruct", stack, "-o", archive, "--report", report] + args
            if "--overwrite" in rec_help:
                cmd.append("--overwrite")
            r = bl.run_timed(cmd, out / "reconstruct.log")
            if not r.ok():
                case.skip(f"reconstruct {size} {noise} {name}: {r.why()}")
                continue
            em.add_time_rows(case, "virtual", name, size, noise, mp, r, report)
            errs = em.evaluate(env, eval_help, archive, stack, out)
            if errs is None:
                case.skip(f"evaluate {size} {noise} {name}: see {out}/evaluate.log")
                continue
            for metric, (value, unit) in errs.items():
                case.add("virtual", name, size, noise, metric, value, unit)
        case.flush()
    em.write_sentences(case, grid)


def microbench(env, case):
    """The per-pixel kernels' Google Benchmark (host/estimator/estimator_bench.cpp, by
    "normals", built as impasto_estimator_bench) and, on the very same synthetic stack, the
    numpy peer (host/estimator/bench/numpy_reference.py): speed ratio, and how far apart
    their normals are (the peer checks itself against the C++ normals, --dump/--check)."""
    exe = env.build / "bench" / "impasto_estimator_bench"
    if not exe.exists():
        case.skip("impasto_estimator_bench (host/estimator/estimator_bench.cpp) is not built")
        return
    case.progress("impasto_estimator_bench (Google Benchmark, per-pixel kernels)")
    # The 24 MP run needs ~10 GB and minutes; quick runs the 1 MP cases only.
    filt = ["--benchmark_filter=BM_PhotometricPass/1000/1000"] if env.quick else []
    n = em.google_bench_rows(case, exe, env.raw / "estimator_bench.json",
                             env.raw / "estimator_bench.log", "estimator_bench", env.quick,
                             filt)
    if not n:
        return
    rows = [(float(r[6]), r[2]) for r in case.rows if r[1] == "estimator_bench"]
    worst = min(rows)
    case.say(f"- per-pixel pass (flat-field, selection, normals, reflectance; Google "
             f"Benchmark): slowest configuration {worst[1]} at {worst[0]:.2f} MP/s (target "
             f"≥ 50 MP/s: {'met' if worst[0] >= 50 else 'NOT met'}).")
    peer = env.root / "host" / "estimator" / "bench" / "numpy_reference.py"
    if not peer.exists():
        case.skip("numpy peer host/estimator/bench/numpy_reference.py is not in this tree")
        return
    if not env.py_has("numpy"):
        case.skip("numpy peer: BENCH_PY has no numpy (the venv could not be made)")
        return
    dump = env.raw / "estimator_dump"
    dump.mkdir(parents=True, exist_ok=True)
    d = bl.run_timed([exe, "--dump", dump], env.raw / "estimator_dump.log")
    case.progress("numpy peer on the same synthetic 1000x1000 stack")
    args = [env.py, peer, "--size", "1000x1000"] + (["--check", dump] if d.ok() else [])
    r = bl.run_timed(args, env.raw / "numpy_reference.log", timeout_s=1800)
    m = re.search(r"numpy pass (\d+)x(\d+): ([0-9.]+) ms, ([0-9.]+) MP/s", r.stdout)
    if not r.ok() or not m:
        case.skip(f"numpy peer: {r.why()}")
        return
    np_mps = float(m.group(4))
    case.add("estimator_bench", "numpy peer", "1000x1000", "-", "MP_per_s", np_mps, "MP/s")
    case.add("estimator_bench", "numpy peer", "1000x1000", "-", "peak_rss_MiB", r.max_rss_mib,
             "MiB")
    c = re.search(r"numpy vs C\+\+ normals \(256x256\): mean ([0-9.]+) deg, max ([0-9.]+)",
                  r.stdout)
    if c:
        case.add("estimator_bench", "numpy peer", "256x256", "-",
                 "normals_vs_cpp_mean_deg", float(c.group(1)), "deg")
        case.add("estimator_bench", "numpy peer", "256x256", "-",
                 "normals_vs_cpp_max_deg", float(c.group(2)), "deg")
    for mps, name in rows:
        if "/1000/1000/" not in name:
            continue
        case.add("estimator_bench", name, "1000x1000", "-", "speedup_vs_numpy", mps / np_mps,
                 "x")
        case.say(f"- {name}: {mps / np_mps:.1f}× the numpy peer's {np_mps:.2f} MP/s on the "
                 "same stack" + (f"; their normals differ by {float(c.group(1)):.3f}° mean, "
                                 f"{float(c.group(2)):.3f}° max" if c else "") + ".")


if __name__ == "__main__":
    bl.main_guard(main)
