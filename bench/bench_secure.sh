#!/usr/bin/env bash
# Secure vs plain distributed runs, measured in one run of this script (docs/security.md):
#   bench/bench_secure.sh [BUILD_DIR] [REPEATS]
# For each paper case run as clock + 6 agent processes: plain, secure (a new CA per run, made by
# the launcher) and secure with a folder made once (--security-dir): start-up (launcher start
# until the clock says every robot is ready, including making the material), the clock's final
# real-time factor, the whole wall time and the wall time after start-up. Best of REPEATS (default 3) per figure: the machine has 2 cores shared
# with other work. Every run's CSVs are checked against consensus-sim's. Targets (docs/security.md):
# secure start-up <= 2x plain, steady state (case 1 real-time factor, case 2 wall time) <= 1.5x.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
repeats="${2:-3}"
sim="$build/bin/consensus-sim"
launch="$build/bin/consensus-launch"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
now() { date +%s%N; }
# Parenthesised: inside awk's print a bare ">" would redirect into a file named by the number.
calc() { awk "BEGIN { print ($1) }"; }

# one RUN_DIR OPTIONS...: prints "startup_s wall_s realtime_x"
one() {
  local dir=$1 start ready="" line end rt
  shift
  start=$(now)
  while IFS= read -r line; do
    [[ -z $ready && $line == *"robots ready after"* ]] && ready=$(now)
    [[ $line == *"(final)"* ]] && rt=$(grep -oE '[0-9.]+x real time' <<<"$line" | cut -dx -f1)
  done < <("$launch" "$scenario_file" --out "$dir" --overwrite "$@" 2>&1 || echo "exit $?" >"$dir.failed")
  end=$(now)
  if [[ -f $dir.failed ]]; then  # reported, not timed: a failed run has no steady state
    echo "run failed ($scenario $*): $(cat "$dir.failed")" >&2
    rm -f "$dir.failed"
    echo "failed"
    return
  fi
  for csv in "$work/ref"/robot_*.csv; do
    cmp -s "$csv" "$dir/$(basename "$csv")" || { echo "MISMATCH $dir/$(basename "$csv")" >&2; exit 1; }
  done
  echo "$(calc "($ready - $start) / 1e9") $(calc "($end - $start) / 1e9") ${rt:-0}"
}

modes=(plain secure secure-dir)
failures=0
printf '%-18s %-10s %11s %9s %9s %11s\n' scenario mode "start-up s" "wall s" "after s" "realtime x"
for scenario in paper-case1 paper-case2-T0.02 paper-case2-T1; do
  scenario_file="$root/launch/scenarios/$scenario.yaml"
  "$sim" "$scenario_file" --out "$work/ref" --overwrite --quiet >/dev/null 2>&1
  rm -rf "$work/lab"  # permissions follow the graph: one folder per scenario
  "$build/bin/consensus-security" init "$scenario_file" --out "$work/lab" >/dev/null
  declare -A best_start=() best_wall=() best_rt=() best_after=()
  for ((r = 0; r < repeats; r++)); do
    for mode in "${modes[@]}"; do  # interleaved: all see the same background load
      options=()
      [[ $mode == secure ]] && options=(--secure)
      [[ $mode == secure-dir ]] && options=(--security-dir "$work/lab")
      read -r s w x < <(one "$work/$mode" "${options[@]}")
      if [[ $s == failed ]]; then failures=$((failures + 1)); continue; fi
      if [[ -z ${best_start[$mode]:-} ]] || (($(calc "($s < ${best_start[$mode]})"))); then best_start[$mode]=$s; fi
      if [[ -z ${best_wall[$mode]:-} ]] || (($(calc "($w < ${best_wall[$mode]})"))); then best_wall[$mode]=$w; fi
      if [[ -z ${best_rt[$mode]:-} ]] || (($(calc "($x > ${best_rt[$mode]})"))); then best_rt[$mode]=$x; fi
      a=$(calc "$w - $s")
      if [[ -z ${best_after[$mode]:-} ]] || (($(calc "($a < ${best_after[$mode]})"))); then best_after[$mode]=$a; fi
    done
  done
  for mode in "${modes[@]}"; do
    printf '%-18s %-10s %11.2f %9.2f %9.2f %11.1f\n' "$scenario" "$mode" "${best_start[$mode]}" \
      "${best_wall[$mode]}" "${best_after[$mode]}" "${best_rt[$mode]}"
  done
  for mode in secure secure-dir; do
    printf '%-18s %-10s %10.2fx %8.2fx %8.2fx %10.2fx\n' "$scenario" "/plain" \
      "$(calc "${best_start[$mode]} / ${best_start[plain]}")" \
      "$(calc "${best_wall[$mode]} / ${best_wall[plain]}")" \
      "$(calc "${best_after[$mode]} / ${best_after[plain]}")" \
      "$(calc "${best_rt[plain]} / ${best_rt[$mode]}")"
  done
  unset best_start best_wall best_rt best_after
done
echo "failed runs (not timed): $failures"
echo "(/plain rows: secure, then secure-dir, over plain for times, plain over secure for the"
echo " real-time factor; best of $repeats; 'after' = wall - start-up)"
