#!/usr/bin/env bash
# The speed-against-error benchmark (`./booth bench [--quick]`): every method beside its
# peers, measured in this one run.  Writes build/bench/{report.md,results.csv,
# speed_vs_error.svg}; per-case raw outputs under build/bench/cases and build/bench/raw.
# Usage: tests/bench/run_bench.sh BUILD_DIR [--quick] [--save]
#   --save  also copies report.md, results.csv and speed_vs_error.svg to tests/bench/results/
#           (the committed latest run the README shows).
set -euo pipefail
# The whole script is one { ... } block: bash parses it before running any of it, so editing
# this file during a (long, full) run cannot change what that run does.
{
build_dir="$(cd "${1:?build dir}" && pwd)"
shift
quick=0
save=0
for a in "$@"; do
  case "$a" in
    --quick) quick=1 ;;
    --save) save=1 ;;
    *) echo "run_bench: unknown option $a" >&2; exit 2 ;;
  esac
done
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
# BENCH_OUT_DIR: somewhere else than BUILD_DIR/bench (e.g. a full run beside a quick one).
out="${BENCH_OUT_DIR:-$build_dir/bench}"
mkdir -p "$out/cases" "$out/raw" "$out/notes"
rm -f "$out/cases/"*.csv "$out/notes/"*.md "$out/raw/case_seconds.csv"
run_start=$SECONDS
progress() { printf 'bench: [%5d s] %s\n' "$((SECONDS - run_start))" "$*"; }
# Seconds each case took, for the report (targets_case.py) and the progress lines.
case_start=$SECONDS
case_done() {
  local spent=$((SECONDS - case_start))
  echo "$1,$spent" >> "$out/raw/case_seconds.csv"
  progress "case $1 done in ${spent} s"
  case_start=$SECONDS
}


# The machine, at the top of the report.
{
  echo "cores: $(nproc)"
  echo "cpu: $(lscpu 2>/dev/null | sed -n 's/^Model name:[[:space:]]*//p' | head -1)"
  echo "memory: $(free -g | awk '/^Mem:/ {print $2 " GiB"}')"
  echo "date: $(date -u +%Y-%m-%dT%H:%MZ)"
  echo "mode: $([ $quick = 1 ] && echo quick || echo full)"
  echo "commit: $(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)"
} > "$out/machine.txt"

# Peers that live in Python: a venv the benchmark creates, with pinned versions.
venv="$out/venv"
# tifffile: the numpy peer reads the simulated stacks' 16-bit TIFF frames.
py_pins=(colour-science==0.4.7 numpy==2.4.6 scipy==1.17.1 tifffile==2026.3.3)
have_venv=0
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import colour, scipy, tifffile" 2>/dev/null; then
  have_venv=1
else
  progress "creating the peers' venv ($venv: ${py_pins[*]})"
  if { [ -x "$venv/bin/pip" ] || python3 -m venv "$venv"; } && "$venv/bin/pip" install -q "${py_pins[@]}"; then
    have_venv=1
  else
    progress "could not create the venv: colour-science and numpy peers are skipped"
  fi
fi
py="$([ $have_venv = 1 ] && echo "$venv/bin/python" || echo python3)"
case_done venv

# --- spectral recovery: ColorChecker + CIE 2017 through every camera, A -> D65 ------------
progress "case spectral: colour-science recoveries from true XYZ (Otsu 2018, Jakob 2019, Mallett 2019)"
cs_dir="$out/raw/spectral_cs"
if [ $have_venv = 1 ]; then
  mkdir -p "$cs_dir"
  "$venv/bin/python" "$here/spectral_recovery_cs.py" "$root/calibration/data" "$cs_dir" \
    $([ $quick = 1 ] && echo --quick) 2>"$out/raw/spectral_cs.log"
fi
progress "case spectral: the booth's 3-basis estimate and Wiener estimation, every camera"
"$build_dir/bench/impasto_bench_spectral" "$cs_dir" > "$out/raw/spectral_cameras.csv"
python3 "$here/summarise_spectral.py" "$out/raw/spectral_cameras.csv" "$cs_dir/cs_timing.csv" \
  "$out/cases/spectral.csv"
cp "$here/notes/spectral.md" "$out/notes/spectral.md"
case_done spectral

# --- the other cases are added by their own scripts -------------------------------------
for case_script in "$here"/case_*.sh; do
  [ -e "$case_script" ] || continue
  name="$(basename "$case_script" .sh | sed 's/^case_//')"
  progress "case $name"
  BENCH_QUICK=$quick BENCH_OUT="$out" BENCH_PY="$py" BUILD_DIR="$build_dir" ROOT="$root" \
    bash "$case_script"
  case_done "$name"
done

python3 "$here/make_report.py" "$out"
progress "done: $out/report.md, results.csv, speed_vs_error.svg"
if [ $save = 1 ]; then
  for f in report.md results.csv speed_vs_error.svg; do
    cp "$out/$f" "$here/results/$f.tmp" && mv "$here/results/$f.tmp" "$here/results/$f"
  done
  progress "saved to tests/bench/results/"
fi
exit 0
}
