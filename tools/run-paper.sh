#!/usr/bin/env bash
# The README's main job: install, build, run the paper's three scenarios and plot them.
# Results go to ${RESULTS_DIR:-results}/<scenario>/ (CSV per robot, summary.json, figures/).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${BUILD_DIR:-$root/build}"
results="${RESULTS_DIR:-$root/results}"
BUILD_DIR="$build" bash "$root/tools/build.sh"
mkdir -p "$results"
for scenario in paper-case1 paper-case2-T0.02 paper-case2-T1; do
  echo "== $scenario"
  "$build/agent/consensus-sim" "$root/launch/scenarios/$scenario.yaml" \
    --out "$results/$scenario" --overwrite --quiet
  "$root/tools/consensus-plot" "$results/$scenario"
done
echo
echo "Results and figures:"
for scenario in paper-case1 paper-case2-T0.02 paper-case2-T1; do
  echo "  $results/$scenario/  (figures in $results/$scenario/figures/)"
done
