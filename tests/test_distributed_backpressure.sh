#!/bin/bash
# Back pressure per edge: the clock and the agents of two short paper runs are started by hand
# with a Cyclone config whose writer-history watermark is 1 kB (WhcHigh, not adaptive), so that
# nearly every sample write finds its edge's writer history full of unacknowledged data. Such a
# write fails at once, the edge keeps its batch, stepping pauses and the main thread waits for
# that writer's acks (AgentRun::try_flush). The runs must still be byte-identical to
# consensus-sim, the agents must report full histories (else this test exercised nothing), and
# every edge must still send its samples in batches of its own size. Case 1 has edges of batch 1
# (its zero-delay cycle) and 256 (edges leaving their component) at once; case 2 (T = 0.02 s)
# gives robots two out-edges of batch 20 that block independently.
# Usage: test_distributed_backpressure.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
export CONSENSUS_TRACE=1

# hand_run NAME SCENARIO: the clock and one agent per robot, one run id, domain and the small
# watermark config; all must succeed.
hand_run() {
  local name=$1 scenario=$2 run_id domain config=$work/$1.xml id status
  run_id=$((($$ << 16) + RANDOM + 1))
  domain=$((1 + run_id % 200))
  hand_started_config "$config" "consensus-test-backpressure-$run_id"
  sed -i 's|  </Domain>|    <Internal><Watermarks><WhcHigh>1kB</WhcHigh><WhcHighInit>1kB</WhcHighInit><WhcAdaptive>false</WhcAdaptive></Watermarks></Internal>\n  </Domain>|' "$config"
  grep -q '<WhcHigh>1kB</WhcHigh>' "$config" || fail "$name: could not set the watermark in $config"
  loopback_only_hand "$config"
  local common=(--run-id "$run_id" --domain "$domain" --dds-config "$config")
  mkdir -p "$work/$name"
  timeout --kill-after=5 90 "$clock" "$scenario" --quiet "${common[@]}" \
    >"$work/$name.clock.out" 2>"$work/$name.clock.err" &
  local clock_pid=$! pids=()
  for id in 1 2 3 4 5 6; do
    timeout --kill-after=5 90 "$agent" "$scenario" --id "$id" --out "$work/$name" "${common[@]}" \
      >"$work/$name.agent$id.out" 2>"$work/$name.agent$id.err" &
    pids+=($!)
  done
  status=0
  wait "$clock_pid" || status=$?
  ((status == 0)) || fail "$name: the clock exited with $status: $(tail -n 5 "$work/$name.clock.err")"
  for id in 1 2 3 4 5 6; do
    status=0
    wait "${pids[id - 1]}" || status=$?
    ((status == 0)) || fail "$name: robot $id exited with $status: $(tail -n 5 "$work/$name.agent$id.err")"
  done
  cat "$work/$name".agent*.err >"$work/$name.log"
}

# loopback_only_hand CONFIG: a hand-started config stays on lo, multicast off, peer 127.0.0.1.
loopback_only_hand() {
  grep -q '<NetworkInterface name="lo" multicast="false"/>' "$1" || fail "$1 is not bound to lo"
  grep -q '<AllowMulticast>false</AllowMulticast>' "$1" || fail "$1 allows multicast"
  grep -q '<Peer address="127.0.0.1"/>' "$1" || fail "$1 has no loopback peer"
}

for name in case1 case2-T0.02; do
  t0=$(now_ms)
  shorten "$scenarios/paper-$name.yaml" "$work/$name.yaml" 2.0 "[1, 2]"
  reference "$work/$name.yaml" "$work/$name.ref"
  hand_run "$name" "$work/$name.yaml"
  same_csvs "$work/$name.ref" "$work/$name" "$name, 1 kB writer histories ($(elapsed "$t0") s)"
  messages=$(edge_messages "$work/$name.log" 2000 6 "$(grep -cE '^    - "[0-9]+ -> [0-9]+"' "$work/$name.yaml")")
  echo "$messages" | grep -v "^history full"
  full=$(sed -n 's/^history full: //p' <<<"$messages")
  ((full > 0)) || fail "$name: no write found its writer's history full: the test exercised nothing"
  echo "  $name: $full writes found their edge's history full and were retried"
done
[[ -z $(our_pids) ]] || fail "processes left: $(pgrep -af -- "$work")"

echo "PASS: test_distributed_backpressure ($(elapsed "$started") s)"
