#!/usr/bin/env python3
"""The demo's accuracy and timing lines, from the job's result and `impasto evaluate`'s JSON.

  summarize.py RESULT.json EVALUATION.json [--max-normals-mean-deg D]

RESULT.json is impastod's spool/done/NAME.result.json (capture_ms, last_frame_to_archive_ms,
estimate_ms, write_ms, total_ms); EVALUATION.json is `impasto evaluate ARCHIVE --truth
STACK/truth` (normals.mean_deg / p95_deg; spectral.mean_de00_capture: the mean CIEDE2000
between estimated and true reflectance under the capture illuminant, mean_de00_d65 under D65).
Exit 1 when --max-normals-mean-deg is given and the mean normal error is above it.
"""
import argparse
import json
import sys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("result")
    ap.add_argument("evaluation")
    ap.add_argument("--max-normals-mean-deg", type=float, default=None)
    a = ap.parse_args()
    with open(a.result) as f:
        r = json.load(f)
    with open(a.evaluation) as f:
        ev = json.load(f)
    n = ev.get("normals", {})
    s = ev.get("spectral", {})
    print(f"accuracy:  normals {n.get('mean_deg', float('nan')):.2f}° mean, "
          f"{n.get('p95_deg', float('nan')):.2f}° p95 ({n.get('evaluated', 0)} px); "
          f"ΔE00 {s.get('mean_de00_capture', float('nan')):.2f} under {s.get('capture_illuminant', '?')}, "
          f"{s.get('mean_de00_d65', float('nan')):.2f} under D65 (mean, against the simulator's truth)")

    def sec(key):
        v = r.get(key)
        return f"{v / 1000.0:.2f} s" if isinstance(v, (int, float)) else "?"

    frames = len(r.get("frames", []))
    print(f"times:     capture {sec('capture_ms')} ({frames} frames), last frame -> archive "
          f"{sec('last_frame_to_archive_ms')} (estimate {sec('estimate_ms')}, archive write "
          f"{sec('write_ms')}), whole job {sec('total_ms')}")
    bound = a.max_normals_mean_deg
    if bound is not None and not n.get("mean_deg", float("inf")) <= bound:
        print(f"summarize: mean normal error {n.get('mean_deg')}° is above the bound {bound}°",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
