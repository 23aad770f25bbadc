#!/usr/bin/env python3
"""Merge the benchmark's per-case results into build/bench/{results.csv, report.md,
speed_vs_error.svg}.  Standard library only, so the report never depends on a venv.

Input: long-format CSV files with the header
    case,dataset,method,size,noise,metric,value,unit
(one measurement per row), plus machine.txt and optional notes/*.md written by
run_bench.sh.  The plot puts, for every (case, dataset, method) that has both, the case's
time metric on x (log) against its error metric on y.
"""
import csv
import math
import pathlib
import sys
from collections import OrderedDict, defaultdict

# For each case: (time metric, error metric, what "better" means), the axes of the plot.
PLOT_AXES = {
    # The per-pixel pass (no file I/O): what both we and the numpy peer time.
    "estimator": ("stage_photometric_pass_s_per_MP", "normal_mean_deg"),
    "diligent": ("s_per_MP", "normal_mean_deg"),
    "realrti": ("s_per_MP", "de00_mean"),
    "spectral": ("us_per_sample", "de00_D65_mean"),
    "renderer": ("s_per_MP", "rel_error"),
}
COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf"]


def read_rows(paths):
    rows = []
    for p in paths:
        with open(p, newline="") as f:
            for r in csv.DictReader(f):
                try:
                    r["value"] = float(r["value"])
                except (ValueError, KeyError):
                    continue
                if math.isfinite(r["value"]):
                    rows.append(r)
    return rows


def fmt(v):
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1000:
        return f"{v:.0f}"
    if a >= 10:
        return f"{v:.1f}"
    if a >= 0.1:
        return f"{v:.3f}"
    return f"{v:.3g}"


def tables(rows):
    out = []
    by_case = OrderedDict()
    for r in rows:
        by_case.setdefault(r["case"], []).append(r)
    for case, rs in by_case.items():
        metrics = list(OrderedDict.fromkeys(f'{r["metric"]} [{r["unit"]}]' for r in rs))
        keyed = OrderedDict()
        for r in rs:
            key = (r["dataset"], r["size"], r["noise"], r["method"])
            keyed.setdefault(key, {})[f'{r["metric"]} [{r["unit"]}]'] = r["value"]
        out.append(f"\n### {case}\n")
        out.append("| dataset | size | noise | method | " + " | ".join(metrics) + " |")
        out.append("|" + "---|" * (4 + len(metrics)))
        for (ds, size, noise, method), vals in keyed.items():
            cells = [fmt(vals[m]) if m in vals else "" for m in metrics]
            out.append(f"| {ds} | {size} | {noise} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def svg_plot(rows, path):
    pts = defaultdict(dict)
    for r in rows:
        axes = PLOT_AXES.get(r["case"])
        if not axes:
            continue
        key = (r["case"], r["dataset"], r["size"], r["noise"], r["method"])
        if r["metric"] == axes[0] and r["value"] > 0:
            pts[key]["x"] = r["value"]
        elif r["metric"] == axes[1]:
            pts[key]["y"] = r["value"]
    pts = {k: v for k, v in pts.items() if "x" in v and "y" in v}
    cases = sorted({k[0] for k in pts})
    w, h, pad = 460, 320, 60
    panels = []
    for ci, case in enumerate(cases):
        ps = [(k, v) for k, v in pts.items() if k[0] == case]
        xs = [math.log10(v["x"]) for _, v in ps]
        ys = [v["y"] for _, v in ps]
        x0, x1 = min(xs) - 0.2, max(xs) + 0.2
        y0, y1 = 0.0, max(ys) * 1.15 if max(ys) > 0 else 1.0
        ox, oy = (ci % 2) * (w + 20), (ci // 2) * (h + 30)
        methods = sorted({k[4] for k, _ in ps})
        g = [f'<g transform="translate({ox},{oy})">',
             f'<rect x="{pad}" y="20" width="{w - pad - 10}" height="{h - pad - 20}" '
             'fill="none" stroke="#444"/>',
             f'<text x="{w / 2}" y="14" text-anchor="middle" font-size="13">{case}</text>',
             f'<text x="{w / 2}" y="{h - 8}" text-anchor="middle" font-size="11">'
             f'{PLOT_AXES[case][0]} (log)</text>',
             f'<text x="12" y="{h / 2}" font-size="11" transform="rotate(-90 12 {h / 2})" '
             f'text-anchor="middle">{PLOT_AXES[case][1]}</text>']
        for t in range(math.floor(x0), math.ceil(x1) + 1):
            if x0 <= t <= x1:
                px = pad + (t - x0) / (x1 - x0) * (w - pad - 10)
                g.append(f'<text x="{px:.1f}" y="{h - pad + 14}" font-size="10" '
                         f'text-anchor="middle">1e{t}</text>')
        for i in range(5):
            yv = y0 + (y1 - y0) * i / 4
            py = h - pad - (yv - y0) / (y1 - y0) * (h - pad - 20)
            g.append(f'<text x="{pad - 4}" y="{py + 3:.1f}" font-size="10" '
                     f'text-anchor="end">{fmt(yv)}</text>')
        for (k, v) in ps:
            px = pad + (math.log10(v["x"]) - x0) / (x1 - x0) * (w - pad - 10)
            py = h - pad - (v["y"] - y0) / (y1 - y0) * (h - pad - 20)
            col = COLOURS[methods.index(k[4]) % len(COLOURS)]
            g.append(f'<circle cx="{px:.1f}" cy="{py:.1f}" r="4" fill="{col}">'
                     f'<title>{k[1]} {k[2]} {k[3]} {k[4]}</title></circle>')
        for mi, m in enumerate(methods):
            col = COLOURS[mi % len(COLOURS)]
            g.append(f'<circle cx="{pad + 10}" cy="{32 + 13 * mi}" r="4" fill="{col}"/>'
                     f'<text x="{pad + 18}" y="{36 + 13 * mi}" font-size="10">{m}</text>')
        g.append("</g>")
        panels.append("\n".join(g))
    rows_n = (len(cases) + 1) // 2
    total_w, total_h = 2 * (w + 20), max(1, rows_n) * (h + 30)
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" width="{total_w}" '
                    f'height="{total_h}" font-family="sans-serif">\n'
                    f'<rect width="100%" height="100%" fill="white"/>\n' + "\n".join(panels) +
                    "\n</svg>\n")


def main():
    out_dir = pathlib.Path(sys.argv[1])
    inputs = sorted((out_dir / "cases").glob("*.csv"))
    rows = read_rows(inputs)
    tmp = out_dir / "results.csv.tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "dataset", "method", "size", "noise", "metric", "value", "unit"])
        for r in rows:
            w.writerow([r["case"], r["dataset"], r["method"], r["size"], r["noise"],
                        r["metric"], r["value"], r["unit"]])
    tmp.replace(out_dir / "results.csv")
    svg_tmp = out_dir / "speed_vs_error.svg.tmp"
    svg_plot(rows, svg_tmp)
    svg_tmp.replace(out_dir / "speed_vs_error.svg")
    machine = (out_dir / "machine.txt").read_text() if (out_dir / "machine.txt").exists() else ""
    notes = ""
    for n in sorted((out_dir / "notes").glob("*.md")):
        notes += "\n" + n.read_text()
    report = ["# Impasto benchmark: speed against error", "", "Machine:", "```", machine.strip(),
              "```", "", "Every figure below was measured in this run, peers beside us. "
              "Time metrics: lower is faster; error metrics: lower is better.",
              "", "![speed against error](speed_vs_error.svg)", notes, tables(rows), ""]
    rep_tmp = out_dir / "report.md.tmp"
    rep_tmp.write_text("\n".join(report))
    rep_tmp.replace(out_dir / "report.md")
    print(f"bench: wrote {out_dir}/report.md, results.csv, speed_vs_error.svg "
          f"({len(rows)} measurements)")


if __name__ == "__main__":
    main()
