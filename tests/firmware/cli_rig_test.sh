#!/usr/bin/env bash
# `impasto rig` end to end against impasto-fw-sim: identify, a 9-step sequence, a lamp held
# and released, status with doses, dose limits, a heartbeat-loss shutdown left by
# `lamp N on`, clear.
# Usage: cli_rig_test.sh IMPASTO FW_SIM SEQUENCE_JSON
set -euo pipefail
impasto="$1"; sim="$2"; seq="$3"
dir="$(mktemp -d)"
"$sim" --link "unix:$dir/link.sock" --control "$dir/ctl.sock" >"$dir/sim.log" 2>&1 &
sim_pid=$!
cleanup() { kill "$sim_pid" 2>/dev/null || true; wait "$sim_pid" 2>/dev/null || true; rm -rf "$dir"; }
trap cleanup EXIT
for _ in $(seq 100); do [ -S "$dir/link.sock" ] && break; sleep 0.02; done
port="unix:$dir/link.sock"
fail() { echo "FAIL: $*" >&2; exit 1; }

out="$("$impasto" rig --port "$port" identify)"
grep -q "board posix-sim lamps 9" <<<"$out" || fail "identify: $out"

out="$("$impasto" rig --port "$port" --stats sequence "$seq")"
[ "$(grep -c ' step ' <<<"$out")" -eq 9 ] || fail "sequence: expected 9 step events: $out"
grep -q "sequence done (9 steps)" <<<"$out" || fail "sequence: no done: $out"
grep -q "timeouts 0" <<<"$out" || fail "sequence: link timeouts: $out"

out="$("$impasto" rig --port "$port" lamp 4 on --hold-ms 300)"
grep -q "lamp 4 off after 300 ms" <<<"$out" || fail "lamp hold: $out"
out="$("$impasto" rig --port "$port" status)"
grep -q "state=idle" <<<"$out" || fail "status: $out"
dose="$(sed -n 's/^lamp 4 dose \([0-9]*\) ms.*/\1/p' <<<"$out")"
[ "$dose" -ge 300 ] || fail "lamp 4 dose $dose ms < 300 ms held"

# The firmware's dose counters and limits: lamp 4's window holds what was just lit; a limit
# past the compiled ceiling is refused by the controller, a lower one is taken.
out="$("$impasto" rig --port "$port" dose --lamp 4)"
window="$(sed -n 's/.* window \([0-9]*\)\/600000 ms in 3600 s .*/\1/p' <<<"$out")"
[ -n "$window" ] && [ "$window" -ge 300 ] || fail "dose window: $out"
set +e
err="$("$impasto" rig --port "$port" dose --lamp 3 --set-window-limit-ms 600001 \
       --set-max-on-ms 20000 --set-min-off-ms 200 2>&1)"; rc=$?
set -e
[ "$rc" -ne 0 ] || fail "a limit above the ceiling was accepted"
grep -q "ceiling" <<<"$err" || fail "ceiling refusal not explained: $err"
out="$("$impasto" rig --port "$port" dose --lamp 3 --set-window-limit-ms 90000 \
       --set-max-on-ms 5000 --set-min-off-ms 1000)"
grep -Eq "lamp 3 dose [0-9]+ ms \(max on 5000 ms\) window [0-9]+/90000 ms .* min off 1000 ms" <<<"$out" \
  || fail "lowered limit not reported: $out"

# Bad input: lamp 9 and a missing sequence file are refused by the command line (CLI11's
# range and existing-file checks) before anything reaches the controller.
set +e
"$impasto" rig --port "$port" lamp 9 on >/dev/null 2>&1; rc=$?
[ "$rc" -ne 0 ] || fail "lamp 9 accepted"
err="$("$impasto" rig --port "$port" sequence /nonexistent.json 2>&1)"; rc=$?
set -e
[ "$rc" -ne 0 ] || fail "missing sequence file accepted"

# `lamp N on` without a hold leaves the lamp to the heartbeat rule: off and latched in ~1 s.
"$impasto" rig --port "$port" lamp 2 on >/dev/null 2>&1
sleep 1.5
out="$("$impasto" rig --port "$port" status)"
grep -q "state=shutdown" <<<"$out" || fail "no shutdown after heartbeat loss: $out"
grep -q "host heartbeat lost" <<<"$out" || fail "wrong reason: $out"
grep -q "lamps=0x000" <<<"$out" || fail "lamp left on: $out"
"$impasto" rig --port "$port" clear | grep -q "shutdown cleared" || fail "clear"
"$impasto" rig --port "$port" status | grep -q "state=idle" || fail "not idle after clear"
echo "cli_rig_test: all checks passed"
