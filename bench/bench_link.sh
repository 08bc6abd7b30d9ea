#!/usr/bin/env bash
# Cost of the robot link, measured in one run of this script:
#   bench/bench_link.sh [BUILD_DIR]
# The paper scenarios as 1 kHz sampled-data controllers, run by consensus-launch twice: with the
# analytic arm inside each agent (clock + 6 agents) and with link robots (clock + 6 agents + 6
# consensus-robot processes on 127.0.0.1, one UDP round trip per control step). Best of three
# wall times each, and the check that both runs wrote the same bits.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
launch="$build/bin/consensus-launch"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

wall() {  # wall seconds of a command, its output discarded; fails with the command
  local start end
  start=$(date +%s.%N)
  "$@" >/dev/null 2>&1 || { echo "failed: $*" >&2; exit 1; }
  end=$(date +%s.%N)
  awk "BEGIN { print $end - $start }"
}
best() { awk "BEGIN { print ($1 < $2) ? $1 : $2 }"; }

printf '%-20s %8s %13s %10s %7s %14s\n' scenario "horizon" "analytic [s]" "link [s]" ratio "link us/step"
for scenario in paper-case1 paper-case2-T0.02 paper-case2-T1; do
  for backend in analytic link; do
    sed -e "s/^gravity: \([0-9.]*\).*/gravity: \1\ncontrol: {mode: sampled}\nhardware: {backend: $backend}/" \
      "$root/launch/scenarios/$scenario.yaml" >"$work/$scenario-$backend.yaml"
  done
  horizon=$(grep -E '^  horizon:' "$work/$scenario-link.yaml" | awk '{print $2}')
  a=1000000 l=1000000
  for repeat in 1 2 3; do  # best of three: the machine has 2 cores and other work
    a=$(best "$(wall "$launch" "$work/$scenario-analytic.yaml" --out "$work/a-$scenario" --overwrite)" "$a")
    l=$(best "$(wall "$launch" "$work/$scenario-link.yaml" --out "$work/l-$scenario" --overwrite)" "$l")
  done
  for csv in "$work/a-$scenario"/robot_?.csv; do
    cmp -s "$csv" "$work/l-$scenario/$(basename "$csv")" || { echo "MISMATCH $csv"; exit 1; }
  done
  printf '%-20s %7ss %13.3f %10.3f %7.2f %14.1f\n' "$scenario" "$horizon" "$a" "$l" \
    "$(awk "BEGIN { print $l / $a }")" "$(awk "BEGIN { print ($l - $a) / ($horizon * 1000) * 1e6 }")"
done
echo "(link us/step: the extra wall time per control step of the whole run, 6 robots in parallel)"
