#!/bin/bash
# Discovery follows the graph (docs/architecture.md), checked on the wire with Cyclone's own trace: a
# generated 24-robot scenario runs with --dds-trace, and every agent's discovery trace names
# (as udp/127.0.0.1:PORT, SPDP and SEDP alike) only the clock and its in- and out-neighbours,
# and all of them; the clock's names every agent. The CSVs still match consensus-sim.
# Usage: test_distributed_discovery_trace.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
robots=24
scenario=$work/trace.yaml
"$src/tools/make-scenario" --robots "$robots" --seed 3 --horizon 0.5 --out "$scenario" >/dev/null ||
  fail "make-scenario failed"
reference "$scenario" "$work/ref"
distributed "$scenario" "$work/run" --dds-trace
run=$work/run

# owner[PORT]: the process (clock or robot id) listening on PORT (discovery) or PORT+1 (data).
declare -A owner
base_of() { sed -nE 's/.*<Base>([0-9]+)<\/Base>.*/\1/p' "$1"; }
p=$(base_of "$run/dds-clock.xml")
[[ -n $p ]] || fail "dds-clock.xml has no port of its own"
owner[$p]=clock owner[$((p + 1))]=clock
for ((id = 1; id <= robots; id++)); do
  p=$(base_of "$run/dds-robot-$id.xml")
  [[ -n $p ]] || fail "dds-robot-$id.xml has no port of its own"
  owner[$p]=$id owner[$((p + 1))]=$id
done

# named FILE: the processes whose ports FILE's trace mentions, sorted (ephemeral ports, i.e. a
# socket for sending only, belong to nobody of the run's listening ports and are skipped).
named() {
  local port
  for port in $(grep -oE 'udp/127\.0\.0\.1:[0-9]+' "$1" | cut -d: -f2 | sort -u); do
    [[ -n ${owner[$port]:-} ]] && echo "${owner[$port]}"
  done | sort -u
}

checked=0
for ((id = 1; id <= robots; id++)); do
  trace=$run/dds-trace-robot-$id.log
  [[ -s $trace ]] || fail "no discovery trace $trace"
  expected=$( (
    echo clock
    grep -oE "\{from: [0-9]+, to: [0-9]+" "$scenario" | awk -v me="$id" \
      '{gsub(/[{},:]/, " "); if ($4 == me && $2 != me) print $2; if ($2 == me && $4 != me) print $4}'
  ) | sort -u)
  got=$(named "$trace" | grep -vx "$id" || true)
  [[ $got == "$expected" ]] ||
    fail "robot $id's discovery trace names {$(echo $got)}, its edges and the clock are {$(echo $expected)}"
  checked=$((checked + 1))
done
clock_named=$(named "$run/dds-trace-clock.log" | grep -vx clock | wc -l)
((clock_named == robots)) || fail "the clock's trace names $clock_named robots, not $robots"
same_csvs "$work/ref" "$run" "$robots robots with discovery traces"
echo "  $checked agents: each trace names only its neighbours and the clock; the clock's all $robots"
echo "PASS: test_distributed_discovery_trace ($(elapsed "$started") s)"
