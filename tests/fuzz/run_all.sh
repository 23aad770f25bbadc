#!/usr/bin/env bash
# Runs every fuzzer of the build for SECONDS each, from a copy of its seed corpus (the
# tree's corpus is never written), JOBS at a time, and prints one line per target:
#   fuzz_<name>: <executions> execs in <s> s (<n>/s), corpus <k> inputs: ok | CRASH <input>
# Exits 1 when any target crashed or broke an invariant (the input is kept in the work dir).
#   run_all.sh BUILD_DIR SECONDS JOBS
set -euo pipefail
build="$(cd "$1" && pwd)"
seconds="$2"
jobs="$3"
src="$(cd "$(dirname "$0")" && pwd)"
work="$build/tests/fuzz/run"
rm -rf "$work"
mkdir -p "$work"

# name fuzzer corpus-dir (the wire-protocol fuzzer's seeds are written by its own CTest
# script, tests/firmware/run_fuzz.cmake, which this reuses unchanged).
targets=()
while read -r name; do
  [ -n "$name" ] && targets+=("$name $build/tests/fuzz/bin/fuzz_$name $src/corpus/$name")
done < "$build/tests/fuzz/targets.txt"
if [ -x "$build/tests/impasto_fuzz_protocol" ]; then
  cmake -DFUZZER="$build/tests/impasto_fuzz_protocol" \
        -DVECTORS="$src/../../protocol/vectors/frames.txt" -DWORK="$work/protocol_seeds" \
        -P "$src/../firmware/run_fuzz.cmake" > "$work/protocol_seeds.log" 2>&1 || true
  targets+=("protocol $build/tests/impasto_fuzz_protocol $work/protocol_seeds/corpus")
fi

run_one() {
  local name="$1" bin="$2" corpus="$3"
  local dir="$work/$name"
  mkdir -p "$dir/corpus"
  cp -r "$corpus/." "$dir/corpus/"
  local rc=0
  (cd "$dir" && "$bin" -max_total_time="$seconds" -max_len=8192 -timeout=20 -rss_limit_mb=2048 \
      -print_final_stats=1 corpus > log 2>&1) || rc=$?
  local execs secs inputs crash
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$dir/log" | tail -1)"
  secs="$(grep -o 'Done [0-9]* runs in [0-9]* second' "$dir/log" | awk '{print $5}' | tail -1)"
  inputs="$(find "$dir/corpus" -type f | wc -l)"
  crash="$(ls "$dir" | grep -E '^(crash|leak|timeout|oom)-' | head -1 || true)"
  local verdict="ok"
  if [ "$rc" -ne 0 ] || [ -n "$crash" ]; then
    verdict="CRASH ${crash:+$dir/$crash} (exit $rc; log $dir/log)"
  fi
  local rate=$(( ${execs:-0} / ${secs:-1} ))
  [ "${secs:-0}" -gt 0 ] || rate=0
  printf 'fuzz_%s: %s execs in %s s (%s/s), corpus %s inputs: %s\n' \
    "$name" "${execs:-0}" "${secs:-?}" "$rate" "$inputs" "$verdict" | tee "$dir/summary"
}

for t in "${targets[@]}"; do
  # shellcheck disable=SC2086
  run_one $t &
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
done
wait
if grep -l CRASH "$work"/*/summary > /dev/null 2>&1; then
  echo "booth fuzz: a fuzzer crashed or broke an invariant (inputs kept under $work)" >&2
  exit 1
fi
