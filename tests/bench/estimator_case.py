#!/usr/bin/env python3
"""Case "estimator": the virtual painting (`impasto simulate`) at several noise levels and
sizes, every method variant of `impasto reconstruct`, errors from `impasto evaluate`, time
per stage (--report), s/MP and peak memory (GNU time), beside the numpy peer
(host/estimator/bench/numpy_reference.py) on the same stacks.  Standard library only; the
peer runs under BENCH_PY.
"""
import pathlib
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
    peer = em.NumpyPeer(env)
    if not peer.available:
        case.skip(peer.why)
    grid = QUICK_GRID if env.quick else FULL_GRID
    for (w, h), noise in grid:
        mp = w * h / 1e6
        size = f"{w}x{h}"
        stack = simulate(env, case, w, h, noise)
        if stack is None:
            continue
        for name, args in variants:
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
        if peer.available:
            case.progress(f"{size} noise={noise} numpy peer")
            peer.run_sim(case, stack, raw / f"{size}_{noise}_numpy", size, noise, mp)
        case.flush()
    em.write_sentences(case, grid)


if __name__ == "__main__":
    bl.main_guard(main)
