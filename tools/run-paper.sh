#!/usr/bin/env bash
# The README's main job: install, build, run the paper's three scenarios with one process per
# robot (consensus-launch: a clock master + 6 agent processes over Cyclone DDS on loopback),
# check each run against the in-process reference simulator byte for byte, and plot it.
# Results go to ${RESULTS_DIR:-results}/<scenario>/ (CSV per robot, summary.json, figures/).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${BUILD_DIR:-$root/build}"
results="${RESULTS_DIR:-$root/results}"
BUILD_DIR="$build" bash "$root/tools/build.sh"
mkdir -p "$results"
scenarios=(paper-case1 paper-case2-T0.02 paper-case2-T1)
for scenario in "${scenarios[@]}"; do
  file="$root/launch/scenarios/$scenario.yaml"
  echo "== $scenario"
  timeout 600 "$build/bin/consensus-launch" "$file" --out "$results/$scenario" --overwrite
  reference="$results/.reference/$scenario"
  "$build/bin/consensus-sim" "$file" --out "$reference" --overwrite --quiet >/dev/null
  for csv in "$reference"/robot_*.csv; do
    cmp -s "$csv" "$results/$scenario/$(basename "$csv")" ||
      { echo "MISMATCH: $scenario $(basename "$csv") differs from the reference simulator"; exit 1; }
  done
  echo "   every robot CSV is identical to the in-process reference simulator's"
  "$root/tools/consensus-plot" "$results/$scenario"
done
rm -rf "$results/.reference"
echo
echo "Results and figures:"
for scenario in "${scenarios[@]}"; do
  echo "  $results/$scenario/  (figures in $results/$scenario/figures/)"
done
