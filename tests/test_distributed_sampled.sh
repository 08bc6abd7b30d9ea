#!/bin/bash
# Sampled-data control over DDS: consensus-launch (1 clock + 6 agent processes, each driving
# its arm through the robot interface) reproduces consensus-sim byte for byte, with the
# analytic and the MuJoCo backend, at 1 kHz and 2 kHz.
# Usage: test_distributed_sampled.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
for backend in analytic mujoco; do
  for step in 0.001 0.0005; do
    name=case2-$backend-$step
    shorten "$scenarios/paper-case2-T0.02.yaml" "$work/$name.yaml" 2.0 "[1, 2]"
    sed -i -e "s/^gravity: \([0-9.]*\).*/gravity: \1\ncontrol: {mode: sampled}\nhardware: {backend: $backend}/" \
      -e "s/^  step: [0-9.]*/  step: $step/" "$work/$name.yaml"
    grep -q "mode: sampled" "$work/$name.yaml" || fail "$name: the scenario was not made sampled"
    t0=$(now_ms)
    reference "$work/$name.yaml" "$work/$name.ref"
    distributed "$work/$name.yaml" "$work/$name"
    same_csvs "$work/$name.ref" "$work/$name" "$name ($(elapsed "$t0") s)"
  done
done
echo "PASS: test_distributed_sampled ($(elapsed "$started") s)"
