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
"$bench" --benchmark_counters_tabular=true | tee "$tmp/cpp.txt"
"$bench" --dump "$tmp"
py=/usr/bin/python3; [ -x "$py" ] || py=python3   # Debian python3-numpy
"$py" "$here/numpy_reference.py" --size 1000x1000 --check "$tmp" | tee "$tmp/numpy.txt"
cpp_mps="$(awk '/BM_PhotometricPass\/1000\/1000\/2/ {for (i = 1; i <= NF; i++) if ($i ~ /MP\/s$/ || $(i) ~ /^[0-9.]+[kM]?\/s$/) print $i}' "$tmp/cpp.txt" | head -1)"
np_mps="$(awk '/numpy pass/ {print $(NF-1)}' "$tmp/numpy.txt")"
echo "C++ (2 threads, 1 MP): ${cpp_mps:-see table}   numpy (1 MP): ${np_mps} MP/s"
