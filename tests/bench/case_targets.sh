#!/usr/bin/env bash
# The targets table of the speed-against-error benchmark (run by run_bench.sh with BENCH_QUICK,
# BENCH_OUT, BENCH_PY, BUILD_DIR, ROOT).  The work is in targets_case.py (standard library;
# peers under BENCH_PY); it fails soft: whatever is missing becomes a "skipped:" note.
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
python3 "$here/targets_case.py" || echo "bench: case targets failed (exit $?); the others still run" >&2
exit 0
