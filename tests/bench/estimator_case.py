#!/usr/bin/env python3
"""Case "estimator": the virtual painting (`impasto simulate`) at several noise levels and
sizes, every method variant of `impasto reconstruct`, errors from `impasto evaluate`, time
per stage (--report), s/MP and peak memory (GNU time), beside the numpy peer
(host/estimator/bench/numpy_reference.py) run on the very stack files `reconstruct` reads and
scored by the same `impasto evaluate` (--normals/--coefficients).  Standard library only; the
peer runs under BENCH_PY (numpy, tifffile).
"""
import os
import pathlib
import re
import shutil
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import benchlib as bl  # noqa: E402
import estimator_metrics as em  # noqa: E402

# Quick: every kind of case, small: the three noise levels on a 0.12 MP painting with every
# variant, and 0.48 MP (realistic noise, the three methods) for speed and the numpy peer.
# Full: 3 sizes up to 6000x4000 (24 MP, the largest) x 3 noise levels, every variant.
QUICK_GRID = [((400, 300), n) for n in ("low", "realistic", "high")] + [((800, 600), "realistic")]
FULL_GRID = [((w, h), n) for (w, h) in ((1000, 1000), (2000, 1500), (6000, 4000))
             for n in ("low", "realistic", "high")]
NUMPY = "numpy peer (robust rules)"
ROBUST = "robust (default)"


def peer_here(env, w, h, noise):
    """Where the numpy peer runs: the largest quick stack; in full, every size at realistic
    noise (the peer's speed, not its noise response, is what the comparison is about)."""
    if env.quick:
        return (w, h) == QUICK_GRID[-1][0] and noise == QUICK_GRID[-1][1]
    return noise == "realistic"


def simulate(env, case, w, h, noise):
    """The stack for (size, noise), cached under raw/stacks: simulating is not what is timed,
    and the seed is fixed, so a cached stack is the same bytes."""
    d = env.raw / "stacks" / f"sim_{w}x{h}_{noise}"
    if (d / "manifest.json").exists() and (d / "truth").is_dir():
        return d
    if d.exists():
        shutil.rmtree(d)
    case.progress(f"simulating {w}x{h} noise={noise}")
    # TIFF frames: the numpy peer reads the same files (tifffile), so both see one stack.
    r = bl.run_timed([env.impasto, "simulate", "--out", d, "--size", f"{w}x{h}", "--noise",
                      noise, "--seed", "1", "--clean", "no", "--format", "tiff"],
                     env.raw / f"sim_{w}x{h}_{noise}.log", timeout_s=7200)
    if not r.ok():
        case.skip(f"impasto simulate {w}x{h} {noise}: {r.why()}")
        return None
    case.add("virtual", "impasto simulate", f"{w}x{h}", noise, "wall_s", r.wall_s, "s")
    return d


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
        # Quick: the improvements only on the small stacks (the larger one: the 3 methods).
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
        if peer_here(env, w, h, noise):
            numpy_peer(env, case, stack, size, noise, mp, raw, eval_help)
        case.flush()
    em.write_sentences(case, grid)


def numpy_peer(env, case, stack, size, noise, mp, raw, eval_help):
    """The numpy peer on the same stack files, its normals and coefficients scored by the same
    `impasto evaluate` against the same truth (the robust archive supplies the basis and the
    capture lamp), and our per-pixel pass's speed over the peer's, both timed without reading
    or writing files."""
    peer = env.root / "host" / "estimator" / "bench" / "numpy_reference.py"
    archive = raw / f"{size}_{noise}_{em.slug(ROBUST)}" / "painting.exr"
    if not peer.exists():
        case.skip("numpy peer host/estimator/bench/numpy_reference.py is not in this tree")
        return
    if not (env.py_has("numpy") and env.py_has("tifffile")):
        case.skip("numpy peer: BENCH_PY lacks numpy/tifffile (the venv could not be made)")
        return
    if not archive.exists() or "--normals" not in eval_help:
        case.skip(f"numpy peer {size} {noise}: needs the robust archive and `impasto evaluate "
                  "--normals/--coefficients`")
        return
    case.progress(f"{size} noise={noise} {NUMPY} (reads the same TIFF stack)")
    out = raw / f"{size}_{noise}_numpy_peer"
    out.mkdir(exist_ok=True)
    basis = env.root / "calibration" / "basis" / "default_basis.csv"
    r = bl.run_timed([env.py, peer, "--stack", stack, "--basis", basis, "--out", out],
                     out / "peer.log", timeout_s=7200)
    m = re.search(r"numpy pass (\d+)x(\d+): ([0-9.]+) ms, ([0-9.]+) MP/s", r.stdout)
    if not r.ok() or not m:
        case.skip(f"numpy peer {size} {noise}: {r.why()}")
        return
    pass_s = float(m.group(3)) / 1e3
    case.add("virtual", NUMPY, size, noise, "stage_photometric_pass_s_per_MP", pass_s / mp, "s/MP")
    case.add("virtual", NUMPY, size, noise, "pass_MP_per_s", mp / pass_s, "MP/s")
    case.add("virtual", NUMPY, size, noise, "wall_s", r.wall_s, "s")
    if r.max_rss_mib is not None:
        case.add("virtual", NUMPY, size, noise, "peak_rss_MiB", r.max_rss_mib, "MiB")
    errs = em.evaluate(env, eval_help, archive, stack, out,
                       extra=["--normals", out / "normals.tif", "--coefficients",
                              out / "coefficients.tif"])
    if errs is None:
        case.skip(f"evaluate of the numpy peer {size} {noise}: see {out}/evaluate.log")
        return
    for metric, (value, unit) in errs.items():
        if not metric.endswith("rel_err"):  # the peer fits no varnish lobe
            case.add("virtual", NUMPY, size, noise, metric, value, unit)
    ours = case.value("virtual", ROBUST, "pass_MP_per_s", size, noise)
    if ours:
        case.add("virtual", ROBUST, size, noise, "speedup_vs_numpy", ours * pass_s / mp, "x")
        get = lambda meth, k: case.value("virtual", meth, k, size, noise)  # noqa: E731
        case.say(f"- {size} noise={noise}, one stack, one metric: our per-pixel pass "
                 f"({len(os.sched_getaffinity(0))} threads) {ours:.2f} MP/s vs the numpy "
                 f"peer's (one thread) {mp / pass_s:.3f} MP/s = "
                 f"{ours * pass_s / mp:.1f}×; normal mean error {bl.fmt(get(ROBUST, 'normal_mean_deg'))}° "
                 f"vs {bl.fmt(get(NUMPY, 'normal_mean_deg'))}°, ΔE00 (D65) "
                 f"{bl.fmt(get(ROBUST, 'de00_D65'))} vs {bl.fmt(get(NUMPY, 'de00_D65'))}.")


def microbench(env, case):
    """The per-pixel kernels' Google Benchmark (host/estimator/estimator_bench.cpp, built as
    impasto_estimator_bench) on its synthetic stack.  The numpy peer is compared on the
    simulated stacks instead (numpy_peer), where both errors are measured too."""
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


if __name__ == "__main__":
    bl.run_case("estimator", "Estimator on the virtual painting (simulated, with truth)",
                microbench, run)
