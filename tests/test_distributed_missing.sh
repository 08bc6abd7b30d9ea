#!/bin/bash
# A robot that never shows up: the clock and 5 of case 2's 6 agents are started by hand (as the
# launcher would, with one run id, domain and loopback config), robot 4 is not. The clock gives
# up after its discovery timeout with a message naming robot 4, and tells the others to stop.
# Usage: test_distributed_missing.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
missing=4
scenario=$work/case2-short.yaml
shorten "$scenarios/paper-case2-T0.02.yaml" "$scenario" 2.0 "[1, 2]"

# Loopback only, like the launcher's local config; the tag keeps this run away from any other.
run_id=$((($$ << 16) + RANDOM + 1))
domain=$((1 + run_id % 200))
config=$work/dds.xml
hand_started_config "$config" "consensus-test-missing-$run_id"
common=(--run-id "$run_id" --domain "$domain" --dds-config "$config")
mkdir -p "$work/out"

# The agents would wait 30 s on their own; the clock's 2 s must be what ends the run.
timeout --kill-after=5 30 "$clock" "$scenario" --quiet "${common[@]}" --discovery-timeout 2 \
  >"$work/clock.out" 2>"$work/clock.err" &
clock_pid=$!
declare -A agent_pid
for id in 1 2 3 5 6; do
  timeout --kill-after=5 30 "$agent" "$scenario" --id "$id" --out "$work/out" "${common[@]}" \
    --discovery-timeout 30 >"$work/agent$id.out" 2>"$work/agent$id.err" &
  agent_pid[$id]=$!
done

status=0
wait "$clock_pid" || status=$?
clock_s=$(elapsed "$started")
((status == 1)) || fail "the clock exited with $status, expected 1: $(cat "$work/clock.err")"
# The clock names robot 4 as never joined. Robots 3 and 5 exchange samples with robot 4 (edges
# 3 -> 4, 4 -> 5), so they joined but cannot finish their own discovery; 1, 2 and 6 are ready
# and must not be named at all.
message=$(grep -m1 "run stopped: not all robots ready after 2" "$work/clock.err" || true)
[[ -n $message ]] || fail "no 'not all robots ready' message from the clock: $(cat "$work/clock.err")"
absent=$(sed -nE 's/.*robot\(s\) ([0-9, ]+) never joined.*/\1/p' <<<"$message")
[[ $absent == "$missing" ]] || fail "expected robot $missing as never joined: $message"
waiting=$(sed -nE 's/.*robot\(s\) ([0-9, ]+) joined but still wait.*/\1/p' <<<"$message")
[[ $waiting == "3, 5" ]] || fail "expected robots 3, 5 as waiting for their neighbours: $message"
echo "  clock after $clock_s s: $(cat "$work/clock.err")"

# Every agent present leaves because of the clock's stop (exit status 3), well before its own
# 30 s discovery timeout.
for id in 1 2 3 5 6; do
  status=0
  wait "${agent_pid[$id]}" || status=$?
  ((status == 3)) ||
    fail "robot $id exited with $status, expected 3 (stopped by the clock): $(cat "$work/agent$id.err")"
done
echo "  the 5 agents were stopped by the clock after $(elapsed "$started") s"
[[ -z $(our_pids) ]] || fail "processes left: $(pgrep -af -- "$work")"

echo "PASS: test_distributed_missing ($(elapsed "$started") s)"
