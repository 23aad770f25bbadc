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
    if d65 and cap:
        out.append(f"- colour: re-rendered under D65 the default's ΔE00 is "
                   f"{d65[-1]['value']:.2f} against {cap[-1]['value']:.2f} under the capture "
                   f"lamp ({d65[-1]['size']}, {d65[-1]['noise']} noise): the 3-basis floor from "
                   "RGB under one lamp (METHOD.md), not a tuning problem.")
    return out


def main():
    env = bl.Env()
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
    f = [r for r in pick(rows, case="renderer", metric="MP_per_s")
         if r["method"] == "fast path (ortho, all cores)"]
    if f:
        table.append(("renderer fast path ≥ 100 MP/s", f"{f[0]['value']:.0f} MP/s "
                      f"({f[0]['size']}, render_bench)", f[0]["value"] >= 100.0))
    else:
        table.append(("renderer fast path ≥ 100 MP/s", "not measured", None))

    # 3. >= 20x the numpy peer's speed at equal or lower error, on the same synthetic stack.
    #    Equal error: the peer's normals agree with ours within 0.1° mean (both solve the same
    #    least squares on the same data; the plot cannot show a smaller difference).
    sp = pick(rows, case="estimator", metric="speedup_vs_numpy")
    agree = pick(rows, case="estimator", method="numpy peer", metric="normals_vs_cpp_mean_deg")
    if sp:
        best = max(sp, key=lambda r: r["value"])
        eq = bool(agree) and agree[0]["value"] < 0.1
        table.append(("≥ 20× numpy at equal or lower error",
                      f"{best['value']:.1f}× ({best['method']}); normals differ "
                      + (f"{agree[0]['value']:.3f}° mean" if agree else "(not checked)"),
                      best["value"] >= 20.0 and eq))
    else:
        table.append(("≥ 20× numpy at equal or lower error", "not measured (numpy peer or "
                      "estimator_bench missing)", None))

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

    lines = ["\n## Targets of the issue (from this run's measurements)\n",
             "| target | measured | met |", "|---|---|---|"]
    for t, m, ok in table:
        lines.append(f"| {t} | {m} | {'n/a' if ok is None else 'yes' if ok else 'NO'} |")
    lines += ["", "Where the project loses (from the rows of this run):"]
    lines += losses(rows, table) or ["- nowhere among the targets measured."]
    try:
        loadavg = pathlib.Path("/proc/loadavg").read_text().split()[:3]
        lines.append(f"\nLoad average at the end of the run (1/5/15 min): {' / '.join(loadavg)} on "
                     f"{len(os.sched_getaffinity(0))} usable cores — on a shared "
                     "machine every time above is inflated by the others' work; ratios measured "
                     "back to back are more trustworthy than absolute times.")
    except OSError:
        pass
    md = env.out / "notes" / "0_targets.md"
    tmp = md.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(md)
    print("bench: [targets] " + "; ".join(
        f"{t}: {'n/a' if ok is None else 'yes' if ok else 'NO'}" for t, _, ok in table))


if __name__ == "__main__":
    bl.main_guard(main)
