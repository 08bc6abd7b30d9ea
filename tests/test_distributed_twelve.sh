#!/bin/bash
# Scaling beyond the paper: a 12-robot scenario from tools/make-scenario (ring plus chords,
# per-edge delays of 0, 5, 13 and 40 steps) runs as 1 clock + 12 agent processes, i.e. more
# processes than Cyclone's default MaxAutoParticipantIndex (9) admits, and matches
# consensus-sim byte for byte with the automatic window and with --window 1; each edge sends its
# samples in batches as long as its delay allows.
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

reference_completes "$scenario" "$work/ref" 3

t0=$(now_ms)
distributed "$scenario" "$work/auto"
ran_as_processes "$work/auto" 12
same_csvs "$work/ref" "$work/auto" "12 robots, automatic window ($(elapsed "$t0") s)"

# Each edge sends a batch when it is full (and when the grant stops its robot, and at the
# horizon), not whenever the robot pauses for an input: that made every batch one sample long in
# this tightly coupled graph. Each robot counts the messages of each out-edge (CONSENSUS_TRACE;
# one reader per edge topic, so a message written is one delivery). An edge's 3001 samples need
# at least ceil(3001 / batch) messages; the upper bound leaves room for grant pauses but not for
# one message per step on an edge whose batch is 5 or more, which the old per-robot stream sent
# to every out-neighbour of a robot with one zero-delay edge.
t0=$(now_ms)
export CONSENSUS_TRACE=1
distributed "$scenario" "$work/traced"
unset CONSENSUS_TRACE
same_csvs "$work/ref" "$work/traced" "12 robots, traced ($(elapsed "$t0") s)"
messages=$(edge_messages "$work/traced.log" 3000 12 "$(grep -c 'delay: ' "$scenario")")
echo "$messages" | grep -v "^history full"
batches=$(grep -oE 'of up to [0-9]+ steps' <<<"$messages" | sort -u | wc -l)
((batches >= 3)) || fail "expected edges of several batch sizes: $(grep -oE 'of up to [0-9]+ steps' <<<"$messages" | sort -u)"
echo "  every edge sent between ceil(3001 / batch) and the bound of its own batch"

t0=$(now_ms)
distributed "$scenario" "$work/w1" --window 1
same_csvs "$work/ref" "$work/w1" "12 robots, window 1 ($(elapsed "$t0") s)"

echo "PASS: test_distributed_twelve ($(elapsed "$started") s)"
