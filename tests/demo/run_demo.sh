#!/usr/bin/env bash
# The booth end to end, as it runs unattended: the lamp controller (impasto-fw-sim), the booth
# daemon (impastod) with the closed-loop simulated camera and its Modbus panel, one job on the
# default virtual painting, then renders, accuracy against the simulator's ground truth, the
# light dose and the times.
#
# Usage: tests/demo/run_demo.sh BUILD_DIR [--size WxH] [--panel-port PORT|auto|0]
#                               [--keep-running] [--out DIR] [--stall-s S]
#                               [--max-normals-mean-deg D]
#   --size          the camera's frame (default 1024x768); the field stays 250 mm wide, so the
#                   pixel pitch is 250 mm / W (0.244 mm at 1024); W >= 512, H/W >= 0.74
#   --panel-port    the Modbus panel's TCP port on 127.0.0.1 (default 1502; auto: a free one;
#                   0: no panel).  A busy port stops the demo before anything runs.
#   --keep-running  leave the booth up after the job (panel readable, drop more jobs) until
#                   Ctrl-C, then stop impastod and the controller cleanly
#   --out           where everything goes (default BUILD_DIR/demo); removed first
#   --stall-s       fail when the journal shows nothing new for this long (default 300)
#   --max-normals-mean-deg  fail when the archive's mean normal error is above D (for CTest)
# Exit 0: the job was done and everything after it was written; 1: a step failed (its log is
# shown); 2: bad usage or a busy panel port.
#
# Calibration is real: the simulator renders the calibration captures a technician would take
# in this booth (an exposure series, chrome spheres, white boards; docs/calibration.md "The
# whole chain through the CLI") and `impasto calibrate linearity|lights|white|bundle` makes the
# bundle from them.  Nothing of the simulator's truth goes into the bundle except what a booth
# also states by hand: the camera's sensitivities and the lamps' spectrum by name, the white
# board's reflectance factor (0.99), and the lux-per-code constant (below).
set -euo pipefail

usage() { sed -n '7,18p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
[ $# -ge 1 ] || usage
build_dir="$1"
shift
size="1024x768"
panel_port="1502"
keep_running=0
out=""
stall_s=300
max_normals=""
while [ $# -gt 0 ]; do
  case "$1" in
    --size) size="${2:?--size WxH}"; shift 2 ;;
    --panel-port) panel_port="${2:?--panel-port PORT|auto|0}"; shift 2 ;;
    --keep-running) keep_running=1; shift ;;
    --out) out="${2:?--out DIR}"; shift 2 ;;
    --stall-s) stall_s="${2:?--stall-s S}"; shift 2 ;;
    --max-normals-mean-deg) max_normals="${2:?--max-normals-mean-deg D}"; shift 2 ;;
    -h|--help) usage ;;
    *) echo "run_demo: unknown option $1" >&2; usage ;;
  esac
done

here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
bin="$(cd "$build_dir/bin" && pwd)"
[ -n "$out" ] || out="$(cd "$build_dir" && pwd)/demo"
impasto="$bin/impasto"
t_start=$SECONDS
die() { echo "run_demo: $*" >&2; exit 1; }
for b in impasto impastod impasto-fw-sim; do
  [ -x "$bin/$b" ] || die "$bin/$b is missing: build first (./booth build)"
done
command -v python3 >/dev/null || die "python3 is needed (./booth build installs it)"

if ! [[ "$size" =~ ^([0-9]+)x([0-9]+)$ ]]; then
  echo "run_demo: --size must be WxH, got \"$size\"" >&2; exit 2
fi
width="${BASH_REMATCH[1]}"
height="${BASH_REMATCH[2]}"
# The field is 250 mm wide whatever the resolution (the booth's camera sees one field), so the
# calibration spheres keep the simulator's layout (Ø 40 mm at (±95, ±70) mm: edges 90 mm from
# the centre line, so H/W >= 0.74).  `calibrate lights` finds the spheres from about 80 px
# across (W >= 512): at 480x360 and below it finds none (measured, seed 2).
if [ "$width" -lt 512 ] || [ $((height * 100)) -lt $((width * 74)) ]; then
  echo "run_demo: --size $size: need W >= 512 and H/W >= 0.74 for the calibration spheres" >&2
  exit 2
fi
pitch_mm="$(python3 -c "print(repr(250.0 / $width))")"

# --- The panel port: refused before anything slow runs -------------------------------------
port_check() {  # prints a free port for "auto"; exit 1 when PORT is taken
  python3 - "$1" <<'EOF'
import socket, sys
port = 0 if sys.argv[1] == "auto" else int(sys.argv[1])
s = socket.socket()
s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as libmodbus's listener does
try:
    s.bind(("127.0.0.1", port))
except OSError as e:
    print(e.strerror)
    sys.exit(1)
print(s.getsockname()[1])
EOF
}
if [ "$panel_port" != "0" ]; then
  if ! [[ "$panel_port" =~ ^([0-9]+|auto)$ ]]; then
    echo "run_demo: --panel-port must be a number, auto or 0, got \"$panel_port\"" >&2; exit 2
  fi
  if ! checked="$(port_check "$panel_port")"; then
    echo "run_demo: the panel's port 127.0.0.1:$panel_port is busy ($checked): another impastod or" \
         "Modbus server is listening there.  Stop it, or run with --panel-port PORT (auto: any" \
         "free port, 0: no panel)." >&2
    exit 2
  fi
  panel_port="$checked"
fi

case "$(realpath -m "$out")" in
  /|"$root"|"$(realpath -m "$HOME")") echo "run_demo: --out $out would remove too much" >&2; exit 2 ;;
esac
rm -rf "$out"
mkdir -p "$out"/{calibration,logs,renders}
cal="$out/calibration"
logs="$out/logs"
step() { printf '\n== %s  [%d s]\n' "$*" $((SECONDS - t_start)); }
# Runs a command with its output in a log; on failure shows the log's tail and stops.
logged() {
  local log="$1"; shift
  if ! "$@" >"$log" 2>&1; then
    echo "run_demo: failed: $*" >&2
    tail -n 30 "$log" >&2
    exit 1
  fi
}
# Waits for a background job started by `bg_logged`; shows its log on failure.
bg_wait() {
  local pid="$1" log="$2" rc=0 p left=()
  wait "$pid" || rc=$?
  for p in "${bg_pids[@]}"; do [ "$p" = "$pid" ] || left+=("$p"); done
  bg_pids=("${left[@]}")  # reaped: its pid may be reused, so never signalled again
  if [ "$rc" -ne 0 ]; then
    echo "run_demo: failed: $(head -n 1 "$log.cmd")" >&2
    tail -n 30 "$log" >&2
    exit 1
  fi
}
bg_logged() {  # LOG CMD...: starts CMD in the background, its pid in $bg_pid
  local log="$1"; shift
  printf '%s\n' "$*" >"$log.cmd"
  "$@" >"$log" 2>&1 &
  bg_pid=$!
  bg_pids+=("$bg_pid")
}
bg_pids=()

fw_pid=""
daemon_pid=""
stop_booth() {
  # A simulation still running when a step failed: stopped, by its pid.
  local p
  for p in "${bg_pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  # impastod first: on SIGTERM it switches every lamp off through the controller, fails the
  # running job "stopped" and exits 0; then the controller.
  if [ -n "$daemon_pid" ]; then
    kill -TERM "$daemon_pid" 2>/dev/null || true
    for _ in $(seq 100); do kill -0 "$daemon_pid" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "$daemon_pid" 2>/dev/null; then
      echo "run_demo: impastod did not stop within 10 s of SIGTERM: killed" >&2
      kill -KILL "$daemon_pid" 2>/dev/null || true
    fi
    local rc=0
    wait "$daemon_pid" 2>/dev/null || rc=$?
    daemon_pid=""
    [ "$rc" -eq 0 ] || echo "run_demo: impastod exited with status $rc (log: $logs/impastod.log)" >&2
  fi
  if [ -n "$fw_pid" ]; then
    kill -TERM "$fw_pid" 2>/dev/null || true
    wait "$fw_pid" 2>/dev/null || true
    fw_pid=""
  fi
}
trap stop_booth EXIT
trap 'echo; echo "run_demo: interrupted: stopping the booth" >&2; exit 130' INT TERM

# --- 1. The simulated booth's calibration captures and the bundle ---------------------------
# One booth, one camera: every capture shares these settings.  Exposure: the white board under
# the top lamp at half of full well for the boards and the painting (they must match: the
# flat-field divides one by the other).  At the simulator's default (0.65) the varnish
# highlights of this painting clip on 1.3 % of the top lamp's samples at 1024x768, and impastod
# refuses such a frame ("lower the exposure", limit 1 %); the operator lowers the exposure, as
# here.  The sphere shots keep the simulator's exposure: they only give geometry, and at 0.5
# the sphere detector's lamp positions came out 3 % short (971 mm for the top lamp at 1 m,
# against 998 mm at 0.65; measured at 1024x768).  Knee 1.0: the painting's camera is linear up
# to full well, so the exposure series is taken with that camera, not with the simulator's
# linearity preset (knee 0.9), whose clipping threshold came out 5 % low (15605 against 16362).
booth_camera='"illuminant": "A", "camera": "Canon EOS 5D Mark II", "camera_distance_mm": 0'
booth_exposure='"sensor": {"exposure_fraction": 0.5, "knee_fraction": 1.0}'
cat >"$cal/linearity_scene.json" <<EOF
{"scene": "linearity", $booth_camera, $booth_exposure}
EOF
cat >"$cal/sphere_scene.json" <<EOF
{"scene": "sphere", $booth_camera, "sensor": {"knee_fraction": 1.0}}
EOF
cat >"$cal/white_scene.json" <<EOF
{"scene": "white", $booth_camera, $booth_exposure}
EOF
cat >"$cal/painting_scene.json" <<EOF
{"scene": "default", $booth_camera, $booth_exposure}
EOF

step "booth: simulated, ${size} at $(printf '%.3f' "$pitch_mm") mm/px (a 250 mm field), booth9 lamps 1 m away"
echo "  simulating the calibration captures and the painting (in $out)"
# The slow part is writing the 16-bit TIFFs (one core each), so three stacks at once.  Each
# capture has its own noise (seed).
sim_common=(--size "$size" --pitch "$pitch_mm" --clean no)
bg_logged "$logs/sim_spheres.log" "$impasto" simulate --scene "$cal/sphere_scene.json" \
  --out "$cal/spheres" "${sim_common[@]}" --seed 2
sph_pid=$bg_pid
bg_logged "$logs/sim_boards.log" "$impasto" simulate --scene "$cal/white_scene.json" \
  --out "$cal/boards" "${sim_common[@]}" --seed 3
brd_pid=$bg_pid
bg_logged "$logs/sim_painting.log" "$impasto" simulate --scene "$cal/painting_scene.json" \
  --out "$out/painting" "${sim_common[@]}" --seed 1
pnt_pid=$bg_pid
logged "$logs/sim_exposures.log" "$impasto" simulate --scene "$cal/linearity_scene.json" \
  --out "$cal/exposures" --size 256x256 --clean no --seed 4

step "calibrate: linearity, lamps from mirror spheres, white boards, bundle"
logged "$logs/calibrate_linearity.log" "$impasto" calibrate linearity --series "$cal/exposures" \
  --out "$cal/linearity.json"
white_level="$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['white_level'])" "$cal/linearity.json")"
echo "  linearity: clipping threshold $(printf '%.0f' "$white_level") (of 16383)"
bg_wait "$sph_pid" "$logs/sim_spheres.log"
logged "$logs/calibrate_lights.log" "$impasto" calibrate lights --images "$cal/spheres" \
  --out "$cal/rig/lights.json" --sphere-diameter-mm 40
python3 - "$cal/rig/lights.json" <<'EOF'
import json, math, sys
lamps = json.load(open(sys.argv[1]))["lamps"]
d = [math.dist(l["position_mm"], (0, 0, 0)) for l in lamps if l.get("position_mm")]
print(f"  lights: {len(lamps)} lamps, {len(d)} positioned, {min(d):.1f}-{max(d):.1f} mm from the canvas centre (rig: 1000)")
EOF
bg_wait "$brd_pid" "$logs/sim_boards.log"
logged "$logs/calibrate_white.log" "$impasto" calibrate white --frames "$cal/boards" \
  --out "$cal/white" --lights "$cal/rig/lights.json" --white-level "$white_level"
flags="$(grep -cE '^(TOP|AZ)[0-9]* .* ok$' "$logs/calibrate_white.log" || true)"
echo "  white: 9 boards and the dark frame averaged ($flags of 9 lamps without flags)"
# Lux at the canvas centre for the dose ledger: --lux-per-code K x the board's green level /
# its reflectance.  A booth measures K once with a lux meter; the simulator has no photometric
# scale, so K = 0.1 lux per code value is a stated constant (800 lx under the top lamp, 570
# under the others, at this exposure).
logged "$logs/calibrate_bundle.log" "$impasto" calibrate bundle --lights "$cal/rig/lights.json" \
  --white "$cal/white" --linearity "$cal/linearity.json" --camera "Canon EOS 5D Mark II" \
  --illuminant A --basis "$root/calibration/basis/default_basis.csv" --white-reflectance 0.99 \
  --lux-per-code 0.1 --out "$out/bundles"
version="$(head -n 1 "$logs/calibrate_bundle.log" | awk '{print $2}')"
echo "  bundle: $out/bundles/$version (current)"

# --- 2. What the camera sees -----------------------------------------------------------------
bg_wait "$pnt_pid" "$logs/sim_painting.log"
# The closed-loop camera returns frame k while the controller lights lamp k, the dark frame
# while none is lit (host/capture/capture.h).  It sees the painting's frames and dark, not the
# white boards: the manifest without "white", the files linked.
mkdir -p "$out/camera"
for f in frames dark.tif camera.csv illuminant.csv; do ln -s "$out/painting/$f" "$out/camera/$f"; done
python3 - "$out/painting/manifest.json" "$out/camera/manifest.json" <<'EOF'
import json, sys
m = json.load(open(sys.argv[1]))
m.pop("white", None)
json.dump(m, open(sys.argv[2], "w"), indent=1)
EOF

# --- 3. The booth: controller, daemon, panel --------------------------------------------------
step "booth: impasto-fw-sim (lamp controller), impastod (camera sim:, panel 127.0.0.1:$panel_port)"
link="$out/fw.sock"
control="$out/fw-control.sock"
# Own sessions (setsid without a fork: a background child of this shell is no group leader,
# so its pid stays $!): a Ctrl-C at the terminal reaches this script only, which stops
# impastod first (lamps off through the controller) and the controller after it.
setsid "$bin/impasto-fw-sim" --link "unix:$link" --control "$control" >"$logs/fw-sim.log" 2>&1 &
fw_pid=$!
for _ in $(seq 100); do [ -S "$link" ] && [ -S "$control" ] && break; sleep 0.05; done
[ -S "$link" ] || { cat "$logs/fw-sim.log" >&2; die "impasto-fw-sim did not open $link"; }
cat >"$out/booth.json" <<EOF
{
  "rig": "unix:$link",
  "camera": "sim:$out/camera?control=$control",
  "calibration": "$out/bundles",
  "spool": "$out/spool",
  "output": "$out/output",
  "modbus": {"address": "127.0.0.1", "port": $panel_port},
  "lamps": {"default": {"settle_ms": 200, "exposure_ms": 100}}
}
EOF
setsid "$bin/impastod" --config "$out/booth.json" >"$logs/impastod.log" 2>&1 &
daemon_pid=$!
journal="$out/spool/journal.jsonl"
for _ in $(seq 100); do
  grep -q '"rig_connected"' "$journal" 2>/dev/null && break
  kill -0 "$daemon_pid" 2>/dev/null || break
  sleep 0.05
done
if ! grep -q '"rig_connected"' "$journal" 2>/dev/null; then
  cat "$logs/impastod.log" >&2
  die "impastod did not start and connect to the controller within 5 s (log above)"
fi
sed 's/^/  impastod: /' "$logs/impastod.log"

# --- 4. One job, followed through the journal and the panel ---------------------------------
job=demo_painting
step "job: $job (artwork demo-virtual-painting) dropped into $out/spool/incoming/"
mkdir -p "$out/spool/incoming"
printf '{"name": "%s", "artwork": "demo-virtual-painting"}\n' "$job" >"$out/spool/incoming/.$job.json"
mv "$out/spool/incoming/.$job.json" "$out/spool/incoming/$job.json"
panel_arg=()
[ "$panel_port" = "0" ] || panel_arg=(--panel "127.0.0.1:$panel_port")
watch_rc=0
python3 "$here/watch_job.py" --spool "$out/spool" --job "$job" --daemon-pid "$daemon_pid" \
  --stall-s "$stall_s" "${panel_arg[@]}" || watch_rc=$?
if [ "$watch_rc" -ne 0 ]; then
  echo "run_demo: the job did not finish (watch_job.py status $watch_rc); impastod's log:" >&2
  tail -n 40 "$logs/impastod.log" >&2
  [ -f "$out/spool/failed/$job.result.json" ] && echo "result: $out/spool/failed/$job.result.json" >&2
  exit 1
fi
result="$out/spool/done/$job.result.json"
archive="$(python3 -c "
import json, os, sys
r = json.load(open(sys.argv[1]))
print(os.path.normpath(os.path.join(sys.argv[2], r['archive'])))" "$result" "$out")"

# --- 5. What the archive gives ----------------------------------------------------------------
step "render, evaluate, dose"
r="$out/renders"
logged "$logs/render_d65_top.log" "$impasto" render "$archive" -o "$r/d65_from_above.png" \
  --illuminant D65 --light az=0,el=90
logged "$logs/render_a_raking.log" "$impasto" render "$archive" -o "$r/a_raking_from_left.png" \
  --illuminant A --light az=180,el=15
logged "$logs/render_moved.log" "$impasto" render "$archive" -o "$r/d65_viewed_from_30deg.png" \
  --illuminant D65 --light az=135,el=45 --view az=0,el=60
"$impasto" evaluate "$archive" --truth "$out/painting/truth" >"$out/evaluation.json" 2>"$logs/evaluate.log" ||
  { cat "$logs/evaluate.log" >&2; die "impasto evaluate failed"; }
logged "$logs/dose.log" "$impasto" dose demo-virtual-painting --ledger "$out/output/dose.jsonl"

step "demo_painting: done in $((SECONDS - t_start)) s"
echo "archive:   $archive"
echo "preview:   $(dirname "$archive")/preview.png"
echo "renders:   $r/d65_from_above.png      D65 from above (az 0, el 90)"
echo "           $r/a_raking_from_left.png  A raking from the left (az 180, el 15)"
echo "           $r/d65_viewed_from_30deg.png  D65 from the upper left (az 135, el 45), viewed from the right 30° off axis (view az 0, el 60)"
echo "report:    $result"
echo "           $out/evaluation.json (impasto evaluate against $out/painting/truth)"
check=()
[ -z "$max_normals" ] || check=(--max-normals-mean-deg "$max_normals")
summary_rc=0
python3 "$here/summarize.py" "$result" "$out/evaluation.json" "${check[@]}" || summary_rc=$?
echo "dose:      $(grep '^total' "$logs/dose.log") (demo-virtual-painting, $out/output/dose.jsonl)"
echo "logs:      $logs/"
[ "$summary_rc" -eq 0 ] || exit 1

if [ "$keep_running" -eq 1 ]; then
  step "the booth stays up: Ctrl-C stops impastod (lamps off) and the controller"
  if [ "$panel_port" != "0" ]; then
    echo "  read the panel (registers 0-9, protocol/modbus.md; -1: once, leave it out to poll every second):"
    echo "    mbpoll -m tcp -a 1 -0 -t 3 -r 0 -c 10 -1 127.0.0.1 -p $panel_port"
    echo "    [0] map_version  [1] booth_state (0 idle, 1 capturing, 2 processing, 3 fault, 4 stopping)"
    echo "    [2] heartbeat  [3] current_lamp (0 off, k = lamp k)  [4] last_error  [5,6] completed"
    echo "    [7,8] failed (high, low word)  [9] jobs queued; the map's later registers: protocol/modbus.md"
    echo "  press start (coil 0) or stop (coil 1):"
    echo "    mbpoll -m tcp -a 1 -0 -t 0 -r 0 127.0.0.1 -p $panel_port 1"
  fi
  echo "  drop another job (write a dot file, then rename it into place):"
  echo "    echo '{\"name\": \"second_look\", \"artwork\": \"demo-virtual-painting\"}' > $out/spool/incoming/.second_look.json &&"
  echo "      mv $out/spool/incoming/.second_look.json $out/spool/incoming/second_look.json"
  echo "  follow it:   tail -f $journal"
  echo "  its result:  $out/spool/done/second_look.result.json, archive $out/output/second_look/painting.exr"
  echo "  the dose:    $impasto dose demo-virtual-painting --ledger $out/output/dose.jsonl"
  trap 'echo; echo "run_demo: Ctrl-C: stopping impastod and the controller"; stop_booth; echo "run_demo: booth stopped"; exit 0' INT TERM
  while kill -0 "$daemon_pid" 2>/dev/null; do sleep 1 & wait $! || true; done
  echo "run_demo: impastod exited by itself; its log: $logs/impastod.log" >&2
  tail -n 20 "$logs/impastod.log" >&2
  exit 1
fi
