#!/usr/bin/env python3
"""The issue's targets, judged from this run's rows (runs last: case_targets.sh sorts after
the other cases).  Writes notes/0_targets.md (sorted first into the report): target,
measured, met yes/no — "not measured" when the case that measures it was skipped.
"""
import csv
import os
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import benchlib as bl  # noqa: E402

ROBUST, PAPER, LS = "robust (default)", "paper (w1=1.2,w2=0.1)", "none (least squares)"
NUMPY = "numpy peer (robust rules)"


def load(env):
    rows = []
    for p in sorted((env.out / "cases").glob("*.csv")):
        with open(p, newline="") as f:
            for r in csv.DictReader(f):
                try:
                    r["value"] = float(r["value"])
                except ValueError:
                    continue
                rows.append(r)
    return rows


def megapixels(size):
    try:
        w, h = (int(v) for v in size.split("x"))
        return w * h / 1e6
    except ValueError:
        return 0.0


def pick(rows, **kw):
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def losses(rows, table):
    out = [f"- target not met: {t} — measured {m}." for t, m, ok in table if ok is False]
    for obj in ("ball", "cat"):
        r = pick(rows, case="diligent", dataset=obj, size="96 lights", method=ROBUST,
                 metric="stage_photometric_pass_s_per_MP")
        ls = pick(rows, case="diligent", dataset=obj, size="96 lights", method=LS,
                  metric="stage_photometric_pass_s_per_MP")
        if r and ls and ls[0]["value"] > 0:
            out.append(f"- DiLiGenT {obj}, 96 lights: the robust selection's per-pixel pass "
                       f"costs {r[0]['value'] / ls[0]['value']:.1f}× plain least squares "
                       "(leave-one-out residual refits grow with the light count).")
    d65 = pick(rows, case="estimator", method=ROBUST, metric="de00_D65")
    cap = pick(rows, case="estimator", method=ROBUST, metric="de00_A")
    fl11 = pick(rows, case="estimator", method=ROBUST, metric="de00_FL11")
    if d65 and cap:
        out.append(f"- colour: re-rendered under D65 the default's ΔE00 is "
                   f"{d65[-1]['value']:.2f}" + (f" and under FL11 {fl11[-1]['value']:.2f}"
                                                 if fl11 else "") +
                   f" against {cap[-1]['value']:.2f} under the capture lamp A "
                   f"({d65[-1]['size']}, {d65[-1]['noise']} noise): the 3-basis floor from "
                   "RGB under one lamp (METHOD.md), not a tuning problem.")
    return out


def judge(env, case):
    rows = load(env)
    table = []

    # 1. Per-pixel estimator kernels >= 50 MP/s (Google Benchmark, estimator_bench).
    k = [r for r in pick(rows, case="estimator", dataset="estimator_bench", metric="MP_per_s")
         if r["method"] != "numpy peer"]
    if k:
        best = max(k, key=lambda r: r["value"])
        table.append(("per-pixel estimator ≥ 50 MP/s",
                      f"best configuration {best['method']}: {best['value']:.2f} MP/s "
                      f"({len(k)} configurations)", best["value"] >= 50.0))
    else:
        table.append(("per-pixel estimator ≥ 50 MP/s", "not measured (estimator_bench "
                      "missing)", None))

    # 2. Renderer fast path >= 100 MP/s at 4K.
    #    render_bench has several variants (renderer_case.py names each): the best one at
    #    4K with all cores, named in the row so that it can be judged.
    f = sorted((r for r in pick(rows, case="renderer", dataset="render_bench", metric="MP_per_s")
                if r["method"].startswith("fast path (ortho, all cores)")),
               key=lambda r: -r["value"])
    if f:
        table.append(("renderer fast path ≥ 100 MP/s", f"{f[0]['value']:.0f} MP/s "
                      f"({f[0]['size']}, render_bench, best of {len(f)} variants: "
                      f"{f[0]['method'].split(': ')[-1]})", f[0]["value"] >= 100.0))
    else:
        table.append(("renderer fast path ≥ 100 MP/s", "not measured", None))

    # 3. >= 20x the numpy peer's speed at equal or lower error: the same simulated stack
    #    files, both passes timed without file I/O, both scored by `impasto evaluate`.
    #    "Equal" allows 0.05° on the normals' mean error (the peer's exact per-pixel light
    #    directions against our 0.02°-bounded tiles, docs/estimator.md) and 0.05 ΔE00.
    sp = pick(rows, case="estimator", dataset="virtual", metric="speedup_vs_numpy")
    if sp:
        # The largest stack the peer ran on: fixed overheads matter least there.
        best = max(sp, key=lambda r: (megapixels(r["size"]), r["value"]))
        at = dict(case="estimator", dataset="virtual", size=best["size"], noise=best["noise"])
        g = {(m, k): (pick(rows, method=m, metric=k, **at) or [{"value": None}])[0]["value"]
             for m in (ROBUST, NUMPY) for k in ("normal_mean_deg", "de00_D65", "pass_MP_per_s")}
        errs_ok = all(g[(ROBUST, k)] is not None and g[(NUMPY, k)] is not None and
                      g[(ROBUST, k)] <= g[(NUMPY, k)] + 0.05
                      for k in ("normal_mean_deg", "de00_D65"))
        table.append(("≥ 20× numpy at equal or lower error",
                      f"{best['value']:.1f}× on the {best['size']} {best['noise']}-noise stack "
                      f"(per-pixel pass {bl.fmt(g[(ROBUST, 'pass_MP_per_s')])} vs "
                      f"{bl.fmt(g[(NUMPY, 'pass_MP_per_s')], 3)} MP/s); normal mean error "
                      f"{bl.fmt(g[(ROBUST, 'normal_mean_deg')])}° vs "
                      f"{bl.fmt(g[(NUMPY, 'normal_mean_deg')])}°, ΔE00 D65 "
                      f"{bl.fmt(g[(ROBUST, 'de00_D65')])} vs {bl.fmt(g[(NUMPY, 'de00_D65')])} "
                      "(ours vs numpy)", best["value"] >= 20.0 and errs_ok))
    else:
        table.append(("≥ 20× numpy at equal or lower error", "not measured (numpy peer or "
                      "its venv missing)", None))

    # 4. DiLiGenT 9 lights: robust mean and median below least squares and the paper's rule.
    for obj in ("ball", "cat"):
        g = {}
        for m in (ROBUST, PAPER, LS):
            for metric in ("normal_mean_deg", "normal_median_deg"):
                v = pick(rows, case="diligent", dataset=obj, method=m, size="9 lights",
                         metric=metric)
                g[(m, metric)] = v[0]["value"] if v else None
        name = f"DiLiGenT {obj} 9-light: mean & median < LS and paper"
        if any(v is None for v in g.values()):
            table.append((name, "not measured", None))
            continue
        ok = all(g[(ROBUST, mt)] < g[(o, mt)] for o in (PAPER, LS)
                 for mt in ("normal_mean_deg", "normal_median_deg"))
        table.append((name, "mean {:.2f}/{:.2f}/{:.2f}°, median {:.2f}/{:.2f}/{:.2f}° "
                      "(robust/paper/LS)".format(
                          g[(ROBUST, "normal_mean_deg")], g[(PAPER, "normal_mean_deg")],
                          g[(LS, "normal_mean_deg")], g[(ROBUST, "normal_median_deg")],
                          g[(PAPER, "normal_median_deg")], g[(LS, "normal_median_deg")]), ok))

    case.say("| target | measured | met |")
    case.say("|---|---|---|")
    for t, m, ok in table:
        case.say(f"| {t} | {m} | {'n/a' if ok is None else 'yes' if ok else 'NO'} |")
    case.say("")
    case.say("Where the project loses (from the rows of this run):")
    for line in losses(rows, table) or ["- nowhere among the targets measured."]:
        case.say(line)
    times = env.out / "raw" / "case_seconds.csv"
    if times.exists():  # written by run_bench.sh as each case ends
        spent = [ln.split(",") for ln in times.read_text().split()]
        case.say("\nWall time per case (s): " + ", ".join(f"{c} {float(t):.0f}" for c, t in spent)
                 + ".")
    try:
        loadavg = pathlib.Path("/proc/loadavg").read_text().split()[:3]
        case.say(f"\nLoad average at the end of the run (1/5/15 min): {' / '.join(loadavg)} on "
                 f"{len(os.sched_getaffinity(0))} usable cores — on a shared "
                 "machine every time above is inflated by the others' work; ratios measured "
                 "back to back are more trustworthy than absolute times.")
    except OSError:
        pass
    case.progress("; ".join(f"{t}: {'n/a' if ok is None else 'yes' if ok else 'NO'}"
                            for t, _, ok in table))


if __name__ == "__main__":
    # "0_targets": the report sorts the notes by name, so the targets come first.
    bl.run_case("0_targets", "Targets of the issue (from this run's measurements)", judge)
