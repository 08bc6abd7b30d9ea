#!/bin/bash
# Real-time mode (consensus-launch --realtime; docs/hardware.md, "Real-time mode"), one case
# per call:
#   identity  every delay covers the latency plus a period: the run reproduces the lockstep
#             sampled run (consensus-sim) byte for byte, and says that no sample was late;
#             run as root, every agent holds the idle-state limit and records it
#   zerodelay a zero-delay edge: consensus-check --realtime warns beforehand, the run completes
#             and counts that edge's samples late
#   unprivileged  run as nobody (root only, else skipped with 77): the launcher says once that
#             SCHED_FIFO, mlockall and the idle-state limit are not permitted, the run goes
#             on and records it
#   robotkill / robotfreeze / agentkill  a consensus-robot killed or frozen, or an agent killed,
#             ends the run within a bounded time naming it; with the agent gone, the robot
#             stand-in stops its arm by its own watchdog
# Thresholds are generous: this 2-core machine is shared with other builds.
# Usage: test_distributed_realtime.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR CASE
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
mode=${6:?case: identity, zerodelay, unprivileged, robotkill, robotfreeze or agentkill}
check=$(dirname "$launch")/consensus-check
started=$(now_ms)

# realtime_scenario DEST BACKEND HORIZON DELAY: case 2 as a 1 kHz sampled-data run.
realtime_scenario() {
  shorten "$scenarios/paper-case2-T0.02.yaml" "$1" "$3" "[1, 2]"
  sed -i -e "s/^gravity: \([0-9.]*\).*/gravity: \1\ncontrol: {mode: sampled}\nhardware: {backend: $2}/" \
    -e "s/^  delay: 0.02/  delay: $4/" "$1"
  grep -q "^  delay: $4\$" "$1" || fail "could not set the delay of $1"
}

# late_samples DIR: the run's late samples (summary.json), or fail if it has no real-time part.
late_samples() {
  python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["realtime"]["late_samples"])' \
    "$1/summary.json" || fail "$1/summary.json has no real-time figures"
}

# await_progress LOG PID: waits until the clock has printed a progress line (the run is 1 s
# past its start), failing if the launcher ended first.
await_progress() {
  for ((i = 0; i < 1500; i++)); do
    grep -q "^clock: t = " "$1" && return 0
    kill -0 "$2" 2>/dev/null || fail "the run ended before the fault: $(tail -n 20 "$1")"
    sleep 0.02
  done
  fail "no progress line within 30 s: $(tail -n 20 "$1")"
}

case $mode in
identity)
  # 150 ms delays: a sample is late only if the machine stalls a process that long. If one
  # was late all the same, the bits may differ legitimately: the run is repeated (at most 3
  # times); identity is required of every run that reports no late sample.
  realtime_scenario "$work/s.yaml" analytic 3.0 0.15
  reference "$work/s.yaml" "$work/ref"
  for attempt in 1 2 3; do
    distributed "$work/s.yaml" "$work/rt$attempt" --realtime
    grep -q "deadline misses" "$work/rt$attempt.log" || fail "no real-time progress line: $(tail -n 5 "$work/rt$attempt.log")"
    # Real time keeps Cyclone's 100 ms heartbeat: it is what repairs a lost last sample.
    grep -q '<HeartbeatInterval>100ms</HeartbeatInterval>' "$work/rt$attempt/dds-robot-1.xml" ||
      fail "dds-robot-1.xml of a real-time run lacks the 100 ms heartbeat interval"
    late=$(late_samples "$work/rt$attempt")
    if ((late == 0)); then
      same_csvs "$work/ref" "$work/rt$attempt" "real time, attempt $attempt, no late sample"
      python3 - "$work/rt$attempt/summary.json" <<'PY' || fail "the real-time figures are incomplete"
import json, sys
s = json.load(open(sys.argv[1]))
rt = s["realtime"]
assert rt["cycles"] == 6 * 3001, rt
for robot in s["robots"]:
    r = robot["realtime"]
    assert r["pacing"] == "host clock" and r["cycles"] == 3001, r
    # Run as root: every agent holds the idle-state limit, and says whether it binds here.
    assert ", idle exit latency <= 0 us (" in r["host"], r["host"]
    assert r["period_jitter"]["count"] == 3000 and r["period_jitter"]["max_s"] > 0, r
    # One host: every instant is on its own clock, the clock's, with no offset to apply.
    assert r["time_base"] == {"clock": "CLOCK_MONOTONIC of the clock's host", "measured_offset": False,
                              "offset_s": 0.0, "uncertainty_s": 0.0}, r["time_base"]
    for e in r["edges"]:
        assert e["delay_steps"] == 150 and e["late_samples"] == 0, e
        # One message per sample 0..3000; the last may come after the receiver finished, and a
        # writer whose history was full sends two samples in one message.
        assert 2990 <= e["latency"]["count"] <= 3001 and 0 < e["latency"]["p50_s"] < 0.15, e
print("  misses %d of %d cycles, worst jitter p99 %.3f ms, worst latency p99 %.3f ms"
      % (rt["deadline_misses"], rt["cycles"], 1e3 * rt["worst_period_jitter_p99_s"],
         1e3 * rt["worst_latency_p99_s"]))
PY
      echo "PASS: test_distributed_realtime identity ($(elapsed "$started") s)"
      exit 0
    fi
    echo "  attempt $attempt: $late samples late (the machine stalled a process >= 150 ms): repeated"
  done
  fail "every real-time run had late samples: the machine is too loaded to test identity"
  ;;
zerodelay)
  realtime_scenario "$work/s.yaml" analytic 2.0 0.02
  sed -i 's/^    - "1 -> 2"$/    - {from: 1, to: 2, delay: 0}/' "$work/s.yaml"
  grep -q "delay: 0}" "$work/s.yaml" || fail "could not give edge 1 -> 2 no delay"
  status=0
  "$check" "$work/s.yaml" --realtime >"$work/check.log" 2>&1 || status=$?
  ((status == 0)) || fail "consensus-check failed ($status): $(cat "$work/check.log")"
  grep -q "edge 1 -> 2 has no delay: in real time each of its samples is at least one period" \
    "$work/check.log" || fail "consensus-check does not warn: $(cat "$work/check.log")"
  if "$check" "$work/s.yaml" | grep -q "realtime-zero-delay"; then
    fail "consensus-check warns about real time without --realtime"
  fi
  echo "  consensus-check --realtime: $(grep -m1 -o 'edge 1 -> 2 has no delay[^;]*' "$work/check.log")"
  distributed "$work/s.yaml" "$work/rt" --realtime
  grep -q "consensus-launch: warning: edge 1 -> 2 has no delay" "$work/rt.log" ||
    fail "the launcher does not warn: $(head -n 5 "$work/rt.log")"
  python3 - "$work/rt/summary.json" <<'PY' || fail "the zero-delay edge's late samples are not counted"
import json, sys
s = json.load(open(sys.argv[1]))
robot2 = next(r for r in s["robots"] if r["id"] == 2)["realtime"]
edge = next(e for e in robot2["edges"] if e["from"] == 1)
# Cycles 1..2000 read sample k of robot 1, sent at robot 1's cycle k: never there by the
# deadline of cycle k. Cycle 0 reads the initial sample, sent before the start.
assert edge["delay_steps"] == 0 and edge["late_samples"] == 2000, edge
assert s["realtime"]["late_samples"] >= edge["late_samples"], s["realtime"]
print("  edge 1 -> 2: %d of 2001 samples late; the run completed (%s)" % (edge["late_samples"], s["status"]))
PY
  ;;
unprivileged)
  if ((EUID != 0)) || ! command -v setpriv >/dev/null; then
    echo "SKIP: needs root and setpriv to run the launcher as nobody"
    exit 77
  fi
  realtime_scenario "$work/s.yaml" analytic 1.0 0.02
  sed -i -e "s/^  checkpoints: .*/  checkpoints: [1]/" "$work/s.yaml"
  chmod 755 "$work" && chmod 644 "$work/s.yaml"
  mkdir -m 777 "$work/out"
  status=0
  timeout --kill-after=5 60 setpriv --reuid=65534 --regid=65534 --clear-groups \
    "$launch" "$work/s.yaml" --out "$work/out/rt" --realtime >"$work/rt.log" 2>&1 || status=$?
  ((status == 0)) || fail "the unprivileged run failed ($status): $(tail -n 10 "$work/rt.log")"
  for what in "SCHED_FIFO 80 not permitted" "mlockall not permitted" \
    "idle-state limit (/dev/cpu_dma_latency) not permitted (Permission denied)"; do
    [[ $(grep -c "consensus-launch: real time: $what.*the run goes on without it" "$work/rt.log") == 1 ]] ||
      fail "not said exactly once that $what: $(head -n 10 "$work/rt.log")"
  done
  grep -q '"host": "normal priority, memory not locked"' "$work/out/rt/robot_1.json" ||
    fail "robot 1 does not record the host settings it got"
  echo "  $(grep -m1 'SCHED_FIFO' "$work/rt.log")"
  ;;
robotkill | robotfreeze | agentkill)
  # Link robots on their own clocks; link_timeout 1 s bounds the agent's wait for a state,
  # watchdog_periods 200 (0.2 s) keeps a loaded machine's hiccups from stopping the arms.
  realtime_scenario "$work/s.yaml" "link, link_timeout: 1.0, watchdog_periods: 200" 30.0 0.02
  out=$work/rt
  timeout --kill-after=5 120 "$launch" "$work/s.yaml" --out "$out" --realtime >"$work/launch.log" 2>&1 &
  waiter=$!
  await_progress "$work/launch.log" "$waiter"
  case $mode in
  robotkill | robotfreeze)
    victim=$(pgrep -f -- "consensus-robot $work/s.yaml --id 3 ")
    if [[ $mode == robotkill ]]; then
      kill -9 "$victim"
      cause="consensus-robot 3 \(pid $victim\) was killed by signal 9"
    else
      kill -STOP "$victim"
      cause="robot 3 \(127\.0\.0\.1:[0-9]+\): sent no state for 1 s"
    fi
    ;;
  agentkill)
    victim=$(pgrep -f -- "consensus-agent $work/s.yaml --id 3 ")
    kill -9 "$victim"
    cause="robot 3 \(pid $victim\) was killed by signal 9"
    ;;
  esac
  hit_at=$(now_ms)
  status=0
  wait "$waiter" || status=$?
  took=$(($(now_ms) - hit_at))
  if [[ $mode == robotfreeze ]]; then kill -CONT "$victim" 2>/dev/null || true; fi
  echo "  launcher exited with $status, $took ms after the $mode"
  ((status == 1)) || fail "the launcher exited with $status, expected 1: $(tail -n 20 "$work/launch.log")"
  ((took < 15000)) || fail "the run needed $took ms to end (limit 15 s)"
  grep -qE "consensus-launch: run failed: .*$cause" "$work/launch.log" ||
    fail "the launcher does not name the cause: $(tail -n 20 "$work/launch.log")"
  echo "  $(grep -m1 'consensus-launch: run failed' "$work/launch.log")"
  if [[ $mode == agentkill ]]; then
    grep -q "robot 3: no command for 200 periods: arm stopped (zero torque)" "$work/launch.log" ||
      fail "consensus-robot 3 did not stop its arm by itself: $(grep 'robot 3' "$work/launch.log")"
    counters=$(ls "$out".partial-*/robot_3_link.json "$out"/robot_3_link.json 2>/dev/null | head -n 1 || true)
    [[ -n $counters ]] && grep -q '"watchdog_trips": 1' "$counters" ||
      fail "robot 3's counters show no watchdog trip"
    echo "  consensus-robot 3: $(grep -m1 'robot 3: no command' "$work/launch.log")"
    # Every surviving agent stopped its arm when the clock ended the run: only robot 3, whose
    # agent died, shows a watchdog fault.
    python3 - "$(dirname "$counters")" <<'PY' || fail "a surviving robot was not stopped by its agent"
import json, sys
for i in (1, 2, 4, 5, 6):
    c = json.load(open("%s/robot_%d_link.json" % (sys.argv[1], i)))
    assert c["fault"] == "none" and c["watchdog_trips"] == 0 and "stop command" in c["exit"], (i, c["fault"], c["exit"])
c = json.load(open("%s/robot_3_link.json" % sys.argv[1]))
assert c["fault"] == "watchdog", c["fault"]
print("  robots 1, 2, 4, 5, 6 stopped by their agents' stop commands; only robot 3 by its watchdog")
PY
    # The failed run's summary keeps the figures: the survivors' loops and robot 3's trip.
    python3 - "$(dirname "$counters")/summary.json" <<'PY' || fail "the failed run's summary lacks its real-time figures"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["status"] == "failed", s["status"]
rt = s["realtime"]
assert rt["robot_watchdog_trips"] >= 1 and rt["cycles"] > 0, rt
print("  failed run's summary: %d cycles, %d late samples, %d watchdog trip(s)"
      % (rt["cycles"], rt["late_samples"], rt["robot_watchdog_trips"]))
PY
  fi
  ;;
*) fail "unknown case $mode" ;;
esac
echo "PASS: test_distributed_realtime $mode ($(elapsed "$started") s)"
