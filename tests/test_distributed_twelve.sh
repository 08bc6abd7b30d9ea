#!/bin/bash
# Scaling beyond the paper: a 12-robot scenario from tools/make-scenario (ring plus chords,
# per-edge delays of 0, 5, 13 and 40 steps) runs as 1 clock + 12 agent processes, i.e. more
# processes than Cyclone's default MaxAutoParticipantIndex (9) admits, and matches
# consensus-sim byte for byte with the automatic window and with --window 1.
# Usage: test_distributed_twelve.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
make_scenario=$src/tools/make-scenario
scenario=$work/twelve.yaml

# The generator: deterministic in its seed, and the file is one the loader and the pre-flight
# check accept (the launcher refuses scenarios that fail the check).
"$make_scenario" --robots 12 --seed 7 --horizon 3 --out "$scenario" || fail "make-scenario failed"
"$make_scenario" --robots 12 --seed 7 --horizon 3 --out "$work/again.yaml"
cmp -s "$scenario" "$work/again.yaml" || fail "make-scenario is not deterministic for one seed"
"$make_scenario" --robots 12 --seed 8 --horizon 3 --out "$work/other.yaml"
cmp -s "$scenario" "$work/other.yaml" && fail "make-scenario ignores --seed"
[[ $(grep -c '^  - id: ' "$scenario") == 12 ]] || fail "the scenario does not have 12 robots"
for d in 0.0 0.005 0.013 0.04; do
  grep -q "delay: $d}" "$scenario" || fail "no edge with delay $d s (seed 7 draws all four)"
done
"$make_scenario" --robots 1 --out "$work/bad.yaml" 2>/dev/null && fail "make-scenario accepted 1 robot"

reference "$scenario" "$work/ref"
grep -q "completed at t = 3 s" "$work/ref.log" || fail "reference run incomplete: $(cat "$work/ref.log")"

t0=$(now_ms)
distributed "$scenario" "$work/auto"
grep -q "clock + 12 robot process(es)" "$work/auto.log" ||
  fail "not run as clock + 12 agent processes: $(head -n 3 "$work/auto.log")"
same_csvs "$work/ref" "$work/auto" "12 robots, automatic window ($(elapsed "$t0") s)"

t0=$(now_ms)
distributed "$scenario" "$work/w1" --window 1
same_csvs "$work/ref" "$work/w1" "12 robots, window 1 ($(elapsed "$t0") s)"

echo "PASS: test_distributed_twelve ($(elapsed "$started") s)"
