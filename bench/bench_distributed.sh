#!/usr/bin/env bash
# Distributed run vs the in-process reference simulator, measured in one run of this script:
#   bench/bench_distributed.sh [BUILD_DIR]
# Reports per paper scenario the wall time of consensus-sim and of consensus-launch (clock + 6
# agent processes over Cyclone DDS on loopback) and their ratio; the real-time factor of the
# zero-delay case 1; the per-step cost of a lockstep window of one step; and ddsperf ping/pong
# on the same generated DDS config. Targets (issue "One process per robot"): ratio <= 1.5 at
# T = 0.02 s, <= 1.2 at T = 1 s, case 1 >= 20x real time.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
sim="$build/bin/consensus-sim"
launch="$build/bin/consensus-launch"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

wall() {  # wall seconds of a command, its output discarded
  local start end
  start=$(date +%s.%N)
  "$@" >/dev/null 2>&1
  end=$(date +%s.%N)
  calc "$end - $start"
}
# Parenthesised: inside awk's print a bare ">" would redirect into a file named by the number.
calc() { awk "BEGIN { print ($1) }"; }
fmt() { printf '%.3f' "$1"; }

printf '%-20s %10s %10s %8s %12s\n' scenario "sim [s]" "launch [s]" ratio "realtime x"
for scenario in paper-case1 paper-case2-T0.02 paper-case2-T1; do
  file="$root/launch/scenarios/$scenario.yaml"
  horizon=$(grep -E '^  horizon:' "$file" | awk '{print $2}')
  best_sim=1000000 best_launch=1000000
  for repeat in 1 2 3; do  # best of three: the machine has 2 cores and other work
    s=$(wall "$sim" "$file" --out "$work/sim-$scenario" --overwrite --quiet)
    l=$(wall "$launch" "$file" --out "$work/launch-$scenario" --overwrite)
    best_sim=$(calc "($s < $best_sim) ? $s : $best_sim")
    best_launch=$(calc "($l < $best_launch) ? $l : $best_launch")
  done
  for csv in "$work/sim-$scenario"/robot_*.csv; do
    cmp -s "$csv" "$work/launch-$scenario/$(basename "$csv")" || { echo "MISMATCH $csv"; exit 1; }
  done
  printf '%-20s %10s %10s %8s %12s\n' "$scenario" "$(fmt "$best_sim")" "$(fmt "$best_launch")" \
    "$(fmt "$(calc "$best_launch / $best_sim")")" \
    "$(fmt "$(calc "$horizon / $best_launch")")"
done

# Lockstep cost: case 1 for 2 s (2000 steps) with a one-step window (a clock round trip per
# step) against the automatic window.
short="$work/case1-short.yaml"
sed -e 's/^  horizon: .*/  horizon: 2.0/' -e 's/^  checkpoints: .*/  checkpoints: [1, 2]/' \
  "$root/launch/scenarios/paper-case1.yaml" >"$short"
w1=1000000 wa=1000000
for repeat in 1 2 3; do  # best of three, as above
  s=$(wall "$launch" "$short" --out "$work/w1" --overwrite --window 1)
  a=$(wall "$launch" "$short" --out "$work/wa" --overwrite)
  w1=$(calc "($s < $w1) ? $s : $w1")
  wa=$(calc "($a < $wa) ? $a : $wa")
done
echo
echo "case 1, 2000 steps: window 1 $(fmt "$w1") s, automatic window $(fmt "$wa") s"
echo "lockstep cost per step (window 1 minus automatic): $(fmt "$(calc "($w1 - $wa) / 2000 * 1000000")") us"

# ddsperf round trip on the config the launcher generated for that run.
export CYCLONEDDS_URI="file://$work/wa/dds.xml"
timeout 10 ddsperf -D 5 pong >/dev/null 2>&1 &
sleep 0.5
echo "ddsperf ping/pong on the same config (ping prints half the round trip):"
timeout 10 ddsperf -D 4 ping 2>&1 | grep -E 'mean' | tail -1 | sed 's/^/  /'
wait
