#!/usr/bin/env bash
# The estimator's speed benchmark (issue item 9): the C++ pass at 1 MP (1 and 2 threads) and
# 24 MP, the numpy reference on the same synthetic stack at 1 MP, and their ratio.
#   host/estimator/bench/run_estimator_bench.sh [BUILD_DIR]   (default: build)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="${1:-$here/../../../build}"
bench="$build/bench/impasto_estimator_bench"
[ -x "$bench" ] || { echo "run_estimator_bench: $bench not built (ninja impasto_estimator_bench)" >&2; exit 1; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$bench" --benchmark_counters_tabular=true --benchmark_out="$tmp/cpp.json" --benchmark_out_format=json | tee "$tmp/cpp.txt"
"$bench" --dump "$tmp"
py=/usr/bin/python3; [ -x "$py" ] || py=python3   # Debian python3-numpy
"$py" "$here/numpy_reference.py" --size 1000x1000 --check "$tmp" | tee "$tmp/numpy.txt"
cpp_mps="$(awk '/BM_PhotometricPass\/1000\/1000\/2/ {for (i = 1; i <= NF; i++) if ($i ~ /MP\/s$/ || $(i) ~ /^[0-9.]+[kM]?\/s$/) print $i}' "$tmp/cpp.txt" | head -1)"
np_mps="$(awk '/numpy pass/ {print $(NF-1)}' "$tmp/numpy.txt")"
echo "C++ (2 threads, 1 MP): ${cpp_mps:-see table}   numpy (1 MP): ${np_mps} MP/s"
# Fast path (…/0) against the scalar path (…/1) of the same run: CPU cost per megapixel, the
# figure that does not depend on what else loads the machine.
"$py" - "$tmp/cpp.json" <<'PY'
import json, sys
runs = {b["name"]: b for b in json.load(open(sys.argv[1]))["benchmarks"] if b["name"].startswith("BM_PhotometricPass")}
for size in ("1000/1000", "6000/4000"):
    for threads in ("1", "2"):
        fast = next((b for n, b in runs.items() if n.startswith(f"BM_PhotometricPass/{size}/{threads}/0")), None)
        slow = next((b for n, b in runs.items() if n.startswith(f"BM_PhotometricPass/{size}/{threads}/1")), None)
        if not fast or not slow:
            continue
        print(f"{size} px, {threads} thread(s): fast {fast['MP_per_cpu_s']:.2f} MP/CPU-s "
              f"(wall {fast['MP_per_s']:.2f} MP/s, {100 * fast['fast_frac']:.1f} % all-lights fast path, "
              f"{100 * fast['select_frac']:.1f} % vectorised selection), scalar {slow['MP_per_cpu_s']:.2f} MP/CPU-s "
              f"(wall {slow['MP_per_s']:.2f} MP/s): x{fast['MP_per_cpu_s'] / slow['MP_per_cpu_s']:.2f} per CPU-second")
PY
