#!/usr/bin/env bash
# verify_unit.sh SYSTEMD_ANALYZE UNIT IMPASTOD — `systemd-analyze verify` on the unit, with its
# ExecStart pointed at the built impastod (verify checks that the binary exists).  Fails on a
# non-zero exit or on any complaint naming the unit (unknown keys are only warnings).
set -euo pipefail
analyze="$1" unit="$2" impastod="$3"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
name="$(basename "$unit")"
sed "s#^ExecStart=/usr/local/bin/impastod #ExecStart=$impastod #" "$unit" > "$tmp/$name"
grep -q "^ExecStart=$impastod " "$tmp/$name" || { echo "no ExecStart=/usr/local/bin/impastod in $unit"; exit 1; }
rc=0
out="$("$analyze" verify "$tmp/$name" 2>&1)" || rc=$?
complaints="$(printf '%s\n' "$out" | grep -F "$name" || true)"
if [ "$rc" -ne 0 ] || [ -n "$complaints" ]; then
  printf 'systemd-analyze verify %s: exit %d\n%s\n' "$unit" "$rc" "$out"
  exit 1
fi
echo "systemd-analyze verify $unit: clean"
