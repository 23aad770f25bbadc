#!/usr/bin/env python3
"""Turn impasto_bench_spectral's per-camera CSV into the benchmark's long format: for each
reflectance set and method, the mean over all cameras, and the three cameras the project
names (Canon EOS 5D Mark II, Nikon D5100, Sony ILCE-7RM3) on their own.
colour-science timings come from cs_timing.csv (ms per sample, in the same run).
Usage: summarise_spectral.py PER_CAMERA.csv CS_TIMING.csv OUT.csv
"""
import csv
import sys
from collections import defaultdict

NAMED = ["Canon EOS 5D Mark II", "Nikon D5100", "Sony ILCE-7RM3"]
METRICS = [("de00_A_mean", "dE00"), ("de00_D65_mean", "dE00"), ("de00_D65_median", "dE00"),
           ("de00_D65_p95", "dE00"), ("spectral_rmse", "reflectance")]


def main():
    rows = list(csv.DictReader(open(sys.argv[1])))
    timing = {}
    try:
        for r in csv.DictReader(open(sys.argv[2])):
            timing[("cs_" + r["method"], r["set"])] = float(r["seconds"]) / float(r["samples"]) * 1e6
    except FileNotFoundError:
        pass
    out = csv.writer(open(sys.argv[3], "w", newline=""))
    out.writerow(["case", "dataset", "method", "size", "noise", "metric", "value", "unit"])
    groups = defaultdict(list)
    for r in rows:
        groups[(r["set"], r["method"])].append(r)
    for (set_name, method), rs in groups.items():
        subsets = [("all cameras" if len(rs) > 1 else rs[0]["camera"], rs)]
        subsets += [(c, [r for r in rs if r["camera"] == c]) for c in NAMED]
        for label, sub in subsets:
            if not sub:
                continue
            for m, unit in METRICS:
                v = sum(float(r[m]) for r in sub) / len(sub)
                out.writerow(["spectral", f"{set_name} / {label}", method, len(sub), "none", m,
                              f"{v:.6g}", unit])
            us = timing.get((method, set_name))
            if us is None:
                us = sum(float(r["us_per_sample"]) for r in sub) / len(sub)
            if us > 0:
                out.writerow(["spectral", f"{set_name} / {label}", method, len(sub), "none",
                              "us_per_sample", f"{us:.6g}", "us"])


if __name__ == "__main__":
    main()
