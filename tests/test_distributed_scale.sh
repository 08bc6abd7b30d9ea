#!/bin/bash
# Scale (docs/scaling.md): 64 robots from tools/make-scenario as 1 clock + 64 agent processes with the
# launcher's default timeouts. Discovery follows the graph (fixed participant indices, peers
# are the neighbours and the clock), so start-up takes seconds instead of failing; the CSVs
# match consensus-sim byte for byte.
# Usage: test_distributed_scale.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
robots=64
scenario=$work/scale.yaml
"$src/tools/make-scenario" --robots "$robots" --seed 7 --horizon 3 --out "$scenario" ||
  fail "make-scenario failed"

reference_completes "$scenario" "$work/ref" 3

t0=$(now_ms)
distributed "$scenario" "$work/run"
ran_as_processes "$work/run" "$robots"
ready=$(grep -m1 -oE "$robots robots ready after [0-9.]+ s" "$work/run.log" || true)
[[ -n $ready ]] || fail "no 'robots ready after' line: $(head -n 5 "$work/run.log")"
# An agent's config lists only its neighbours and the clock, the clock's every agent.
[[ $(grep -c '<Peer address=' "$work/run/dds-clock.xml") == "$robots" ]] ||
  fail "dds-clock.xml does not list the $robots agents"
peers=$(grep -c '<Peer address=' "$work/run/dds-robot-1.xml")
((peers >= 3 && peers < 10)) || fail "dds-robot-1.xml lists $peers peers, not its neighbours"
# Local lockstep runs use the longer heartbeat interval (real-time runs keep Cyclone's 100 ms).
grep -q '<HeartbeatInterval>500ms</HeartbeatInterval>' "$work/run/dds-robot-1.xml" ||
  fail "dds-robot-1.xml of a local lockstep run lacks the 500 ms heartbeat interval"
same_csvs "$work/ref" "$work/run" "$robots robots, $ready ($(elapsed "$t0") s)"

echo "PASS: test_distributed_scale ($(elapsed "$started") s)"
