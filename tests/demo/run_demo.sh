#!/usr/bin/env bash
# The booth end to end on its embedded default: a simulated lamp controller (impasto-fw-sim)
# runs the 9-lamp sequence while the simulator stands in for the camera and the painting;
# the stack is reconstructed, checked against its ground truth, and re-rendered.
# Usage: tests/demo/run_demo.sh BUILD_DIR [--size WxH]
set -euo pipefail
build_dir="${1:?build dir}"
shift
size="320x240"
while [ $# -gt 0 ]; do
  case "$1" in
    --size) size="$2"; shift 2 ;;
    *) echo "run_demo: unknown option $1" >&2; exit 2 ;;
  esac
done
bin="$(cd "$build_dir/bin" && pwd)"
root="$(cd "$(dirname "$0")/../.." && pwd)"
out="$(cd "$build_dir" && pwd)/demo"
rm -rf "$out"
mkdir -p "$out"
impasto="$bin/impasto"
step() { printf '\n== %s\n' "$*"; }
has_cmd() { "$impasto" --help 2>/dev/null | grep -qE "^\s+$1(\s|$)"; }

fw_pid=""
cleanup() { if [ -n "$fw_pid" ]; then kill "$fw_pid" 2>/dev/null || true; wait "$fw_pid" 2>/dev/null || true; fi; }
trap cleanup EXIT

if [ -x "$bin/impasto-fw-sim" ] && has_cmd rig; then
  step "lamp controller: impasto-fw-sim on a unix socket"
  sock="$out/fw.sock"
  "$bin/impasto-fw-sim" --link "unix:$sock" --control "$out/fw-control.sock" >"$out/fw-sim.log" 2>&1 &
  fw_pid=$!
  for _ in $(seq 50); do [ -S "$sock" ] && break; sleep 0.1; done
  "$impasto" rig --port "unix:$sock" identify
  step "lamp controller: the booth's nine lamps and a dark frame, one trigger each"
  "$impasto" rig --port "unix:$sock" --stats sequence "$root/firmware/examples/nine_lamps_and_dark.json"
  "$impasto" rig --port "unix:$sock" status
fi

if has_cmd simulate; then
  step "capture: the virtual painting under the booth's 9 lamps ($size)"
  "$impasto" simulate --out "$out/stack" --size "$size" --seed 1
fi
if has_cmd reconstruct && [ -d "$out/stack" ]; then
  step "reconstruct: normals, reflectance, varnish lobe"
  "$impasto" reconstruct "$out/stack" -o "$out/painting.exr" --report "$out/report.json"
fi
if has_cmd evaluate && [ -f "$out/painting.exr" ]; then
  step "evaluate against the simulator's ground truth"
  "$impasto" evaluate "$out/painting.exr" --truth "$out/stack/truth" | tee "$out/evaluation.json"
fi
if has_cmd render && [ -f "$out/painting.exr" ]; then
  step "render: gallery daylight (D65) from above, tungsten (A) raking from the left"
  "$impasto" render "$out/painting.exr" -o "$out/d65_top.png" --illuminant D65 --light az=0,el=90
  "$impasto" render "$out/painting.exr" -o "$out/a_raking.png" --illuminant A --light az=180,el=15
fi
step "demo outputs in $out"
ls -1 "$out"
