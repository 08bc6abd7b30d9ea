#!/bin/bash
# Scaling beyond the paper: a 12-robot scenario from tools/make-scenario (ring plus chords,
# per-edge delays of 0, 5, 13 and 40 steps) runs as 1 clock + 12 agent processes, i.e. more
# processes than Cyclone's default MaxAutoParticipantIndex (9) admits, and matches
# consensus-sim byte for byte with the automatic window and with --window 1; its robots send
# their samples in batches as long as their delays allow.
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

# A robot sends a batch when it is full (and when the grant stops it, and at the horizon), not
# whenever it pauses for an input: that made every batch one sample long in this tightly coupled
# graph. Each robot counts its messages (CONSENSUS_TRACE); the bound leaves room for grant and
# heartbeat pauses but not for one message per step of a robot whose batch is 5 or more.
t0=$(now_ms)
export CONSENSUS_TRACE=1
distributed "$scenario" "$work/traced"
unset CONSENSUS_TRACE
same_csvs "$work/ref" "$work/traced" "12 robots, traced ($(elapsed "$t0") s)"
counted=0
while read -r robot messages batch; do
  limit=$(((3000 / batch + 1) * 6 / 5 + 50))
  ((messages <= limit)) ||
    fail "robot $robot sent $messages sample messages in 3000 steps, batches of up to $batch steps allow $limit"
  counted=$((counted + 1))
done < <(sed -nE 's/.*robot ([0-9]+) computed .* ([0-9]+) sample messages of up to ([0-9]+) steps.*/\1 \2 \3/p' \
  "$work/traced.log")
((counted == 12)) || fail "$counted of 12 robots reported their sample messages: $(grep -m3 computed "$work/traced.log")"

t0=$(now_ms)
distributed "$scenario" "$work/w1" --window 1
same_csvs "$work/ref" "$work/w1" "12 robots, window 1 ($(elapsed "$t0") s)"

echo "PASS: test_distributed_twelve ($(elapsed "$started") s)"
