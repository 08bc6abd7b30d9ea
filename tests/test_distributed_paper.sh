#!/bin/bash
# The paper's three scenarios as 1 clock + 6 agent processes (consensus-launch) reproduce
# consensus-sim byte for byte: each at full length with the automatic window, and shortened
# copies with --window 1 (a barrier every step), --window 7 (smaller than case 2's delays, not
# a divisor of the output interval) and the automatic window. The short copies keep T = 1 s
# at 4 s so that the delayed samples (from t = 1 s on) are really exchanged.
# Usage: test_distributed_paper.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)

shorten "$scenarios/paper-case1.yaml" "$work/case1-short.yaml" 2.0 "[1, 2]"
shorten "$scenarios/paper-case2-T0.02.yaml" "$work/case2-T0.02-short.yaml" 2.0 "[1, 2]"
shorten "$scenarios/paper-case2-T1.yaml" "$work/case2-T1-short.yaml" 4.0 "[1, 2, 4]"

for name in case1-short case2-T0.02-short case2-T1-short; do
  scenario=$work/$name.yaml
  reference "$scenario" "$work/$name.ref"
  for window in 1 7 auto; do
    t0=$(now_ms)
    options=()
    [[ $window == auto ]] || options=(--window "$window")
    distributed "$scenario" "$work/$name.w$window" "${options[@]}"
    if [[ $window != auto ]]; then
      grep -q "window $window steps" "$work/$name.w$window.log" ||
        fail "$name: the launcher did not use window $window: $(head -n 3 "$work/$name.w$window.log")"
    fi
    same_csvs "$work/$name.ref" "$work/$name.w$window" "$name window $window ($(elapsed "$t0") s)"
  done
done

for name in paper-case1 paper-case2-T0.02 paper-case2-T1; do
  t0=$(now_ms)
  reference "$scenarios/$name.yaml" "$work/$name.ref"
  distributed "$scenarios/$name.yaml" "$work/$name"
  ran_as_processes "$work/$name" 6
  same_csvs "$work/$name.ref" "$work/$name" "$name full length, automatic window ($(elapsed "$t0") s)"
done

echo "PASS: test_distributed_paper ($(elapsed "$started") s)"
