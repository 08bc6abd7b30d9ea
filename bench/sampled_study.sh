#!/usr/bin/env bash
# Sampled-data study: the three shipped paper scenarios run as sampled-data controllers
# (control.mode sampled) at 250, 500, 1000 and 2000 Hz on the analytic and the MuJoCo backend,
# plus the continuous reference (the shipped scenario unchanged, h = 1 ms).
# Usage: bash bench/sampled_study.sh [BUILD_DIR (default build)] [OUT (default results/sampled-study)]
# Writes OUT/<scenario>/<backend>-<rate>Hz/ and OUT/<scenario>/continuous/ run folders,
# OUT/study.md, OUT/study.png and OUT/wall_time.txt.
set -euo pipefail

cd "$(dirname "$0")/.."
BUILD_DIR=${1:-build}
OUT=${2:-results/sampled-study}
SIM="$BUILD_DIR/bin/consensus-sim"
[[ -x "$SIM" ]] || { echo "no $SIM: build the consensus-sim target first" >&2; exit 1; }

SCENARIOS=(paper-case1 paper-case2-T0.02 paper-case2-T1)
BACKENDS=(analytic mujoco)
# rate [Hz] -> time.step [s] and output.every [steps]. The shipped files write a row every
# 10 steps of 1 ms (10 ms); every = floor(0.01 / step) keeps the 1, 2, 5, 10, 20, 40 s
# checkpoints on written rows (at 4 ms: every 2 = 8 ms, 1250 steps to 5 s is even).
RATES=(250 500 1000 2000)
declare -A STEP=([250]=0.004 [500]=0.002 [1000]=0.001 [2000]=0.0005)
declare -A EVERY=([250]=2 [500]=5 [1000]=10 [2000]=20)

mkdir -p "$OUT"
start=$(date +%s.%N)

run() {  # run SCENARIO_FILE RUN_DIR [extra args]: never aborts the study
  local file=$1 dir=$2; shift 2
  local t0 t1 rc=0
  t0=$(date +%s.%N)
  "$SIM" "$file" --out "$dir" --overwrite -q "$@" >"$dir.log" 2>&1 || rc=$?
  t1=$(date +%s.%N)
  echo "$rc" >"$dir.rc"
  printf '%-18s %-22s rc=%d %6.2f s  %s\n' "$(basename "$(dirname "$dir")")" "$(basename "$dir")" \
    "$rc" "$(echo "$t1 - $t0" | bc)" "$(tail -n 1 "$dir.log")"
}

for name in "${SCENARIOS[@]}"; do
  src="launch/scenarios/$name.yaml"
  grep -q '^  step: 0\.001' "$src" || { echo "$src: no '  step: 0.001' line" >&2; exit 1; }
  grep -q '^  every: 10\b' "$src" || { echo "$src: no '  every: 10' line" >&2; exit 1; }
  grep -q '^gravity:' "$src" || { echo "$src: no 'gravity:' line" >&2; exit 1; }
  mkdir -p "$OUT/$name"
  run "$src" "$OUT/$name/continuous"
  for backend in "${BACKENDS[@]}"; do
    for rate in "${RATES[@]}"; do
      gen="$OUT/$name/$backend-${rate}Hz.yaml"
      sed -e "/^gravity:/a control: {mode: sampled}\nhardware: {backend: $backend}" \
          -e "s/^  step: 0\.001.*/  step: ${STEP[$rate]}      # sampled study: ${rate} Hz/" \
          -e "s/^  every: 10\b.*/  every: ${EVERY[$rate]}        # a row every $(echo "${STEP[$rate]} * ${EVERY[$rate]} * 1000" | bc) ms/" \
          "$src" >"$gen"
      # The pre-flight RK4 estimate (max K / lambda_lo = 1000 1/s in case 2) refuses
      # h > 2.785 ms; it is a continuous-mode bound, so the sampled runs ignore it and
      # let the run itself show what happens.
      run "$gen" "$OUT/$name/$backend-${rate}Hz" --ignore-check
    done
  done
done

# Extra runs (analytic only), not in the main table:
#  - the order of the sampling error: case 2 (T = 0.02 s) at 4 and 8 kHz as well;
#  - what limits 250 Hz: case 2 at 250 Hz with observer_substeps 4 (the hold stays 4 ms,
#    the observer's RK4 step becomes 1 ms).
name=paper-case2-T0.02
declare -A XSTEP=([4000]=0.00025 [8000]=0.000125)
declare -A XEVERY=([4000]=40 [8000]=80)
for rate in 4000 8000; do
  gen="$OUT/$name/analytic-${rate}Hz.yaml"
  sed -e "/^gravity:/a control: {mode: sampled}\nhardware: {backend: analytic}" \
      -e "s/^  step: 0\.001.*/  step: ${XSTEP[$rate]}/" \
      -e "s/^  every: 10\b.*/  every: ${XEVERY[$rate]}/" \
      "launch/scenarios/$name.yaml" >"$gen"
  run "$gen" "$OUT/$name/analytic-${rate}Hz" --ignore-check
done
for name in paper-case2-T0.02 paper-case2-T1; do
  gen="$OUT/$name/analytic-250Hz-sub4.yaml"
  sed -e "/^gravity:/a control: {mode: sampled, observer_substeps: 4}\nhardware: {backend: analytic}" \
      -e "s/^  step: 0\.001.*/  step: 0.004/" \
      -e "s/^  every: 10\b.*/  every: 2/" \
      "launch/scenarios/$name.yaml" >"$gen"
  run "$gen" "$OUT/$name/analytic-250Hz-sub4" --ignore-check
done

end=$(date +%s.%N)
wall=$(echo "$end - $start" | bc)
printf 'runs %.1f\n' "$wall" >"$OUT/wall_time.txt"
echo "runs: $(printf '%.1f' "$wall") s wall"
/usr/bin/python3 bench/sampled_study.py "$OUT"
end2=$(date +%s.%N)
total=$(echo "$end2 - $start" | bc)
printf 'total %.1f\n' "$total" >>"$OUT/wall_time.txt"
echo "study: $(printf '%.1f' "$total") s wall (runs + report); wrote $OUT/study.md and $OUT/study.png"
