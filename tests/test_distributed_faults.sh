#!/bin/bash
# Faults that must lose nothing and be named right. One fault per MODE:
#   disk     every file is limited to 64 kB (ulimit -f, SIGXFSZ ignored): the agents' writes fail
#            with EFBIG; the launcher exits 1 naming the file and "File too large", and the run
#            folder's summary.json says the run failed and why.
#   tmpfs    (root only, else skipped with 77) the run folder is on a 256 kB tmpfs: "No space
#            left on device", and since not even summary.json fits, no run folder is kept.
#   orphans  the launcher is killed with SIGKILL mid-run: its children follow within 5 s
#            (PR_SET_PDEATHSIG), and the next run into the same folder removes the stale staging.
#   clock    the clock (started by hand, as are the agents) is killed with SIGKILL mid-run: every
#            agent exits 1 within 3 s saying "the clock is gone at step k".
#   timeout  --timeout 10000000000 (s; in ns beyond int64) is capped, not wrapped into a negative
#            limit that ends the run at once: a short run succeeds with consensus-sim's CSVs.
#   frozen   robot 3 is frozen with SIGSTOP: the launcher's failure names robot 3 (the clock's
#            "went silent"), not a survivor that exited with 3 because the clock stopped it.
#   spawn    consensus-agent cannot be started (a copy of the programs in which it has no execute
#            permission: posix_spawn fails with EACCES, as it fails with EAGAIN at the process
#            limit): the launcher stops the clock it already started, waits for it, names the
#            robot and the errno, and keeps no staging folder.
#   clash    two launches at once with the same --run-id (as two `--host a` launches of one
#            multi-host scenario get, from its hash). Local launches reserve disjoint port
#            blocks and their processes list only each other's ports, so they normally never
#            meet and both succeed with consensus-sim's CSVs; if they do meet, at least one fails
#            within 20 s naming the clash ("another process is publishing as ...", both pids, the
#            shared run id, or the holders of taken ports) with a summary that says so.
# Each asserts the exit code, the message, and that no process of the run is left.
# Usage: test_distributed_faults.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR MODE
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
mode=${6:?mode: disk, tmpfs, orphans, clock, timeout, frozen, spawn or clash}

started=$(now_ms)
out=$work/run
# paper-case2-T1 with a long horizon: a fault always lands mid-run (it is cut short anyway).
shorten "$scenarios/paper-case2-T1.yaml" "$work/long.yaml" 2000.0 "[1, 2, 5, 10, 20, 40]"

no_process_left() {
  local left
  for ((i = 0; i < 50; i++)); do
    left=$(pgrep -af -- "$work" | grep -v "^$$ " || true)
    [[ -z $left ]] && return 0
    sleep 0.1
  done
  fail "processes of the run are left: $left"
}

# Rows robot $1 wrote so far into the staging folder (or into folder $2).
rows_of() {
  local f
  for f in ${2:-"$out".partial-*}/"robot_$1.csv"; do [[ -f $f ]] && wc -l <"$f" && return; done
  echo 0
}

# await_rows ID MIN PID [DIR]: until robot ID wrote MIN rows, while PID runs.
await_rows() {
  for ((i = 0; i < 1500; i++)); do
    (($(rows_of "$1" "${4:-}") > $2)) && return 0
    kill -0 "$3" 2>/dev/null || fail "the run ended before the fault: $(tail -n 20 "$work"/*.err)"
    sleep 0.02
  done
  fail "robot $1 wrote no $2 rows within 30 s"
}

case $mode in
disk)
  status=0
  (
    trap '' XFSZ # inherited by every process: write() fails with EFBIG instead
    ulimit -f 64 # kB per file: the CSVs of case 1 are ~480 kB, everything else fits
    timeout --kill-after=5 120 "$launch" "$scenarios/paper-case1.yaml" --out "$out" \
      >"$work/launch.out" 2>"$work/launch.err"
  ) || status=$?
  ((status == 1)) || fail "the launcher exited with $status, expected 1: $(cat "$work/launch.err")"
  cause="cannot write $out.partial-[0-9]+-[A-Za-z0-9]+/robot_[0-9]+\.(csv|json): File too large"
  # The first to exit names the robot: its own exit status, or the clock's account of it.
  grep -qE "consensus-launch: run failed: .*robot [0-9]+ .*$cause" \
    "$work/launch.err" || fail "the launcher's failure does not name the file: $(cat "$work/launch.err")"
  grep -qE "consensus-agent: robot [0-9]+: $cause" "$work/launch.err" ||
    fail "no agent names the file it could not write: $(cat "$work/launch.err")"
  grep -q "run complete" "$work/launch.out" && fail "the clock claims a complete run"
  echo "  $(grep -m1 'consensus-launch: run failed' "$work/launch.err")"
  [[ -f $out/summary.json ]] || fail "no summary.json in the kept folder $out"
  python3 - "$out/summary.json" <<'EOF' || fail "summary.json does not say why (above)"
import json, sys
s = json.load(open(sys.argv[1]))
ok = s.get("status") == "failed" and "File too large" in s.get("failure", "")
print("  summary.json: %s (%s)" % (s.get("status"), s.get("failure")))
sys.exit(0 if ok else 1)
EOF
  ;;
tmpfs)
  mkdir -p "$work/disk"
  mount -t tmpfs -o size=256k tmpfs "$work/disk" 2>/dev/null || {
    echo "SKIP: cannot mount a tmpfs (needs root)"
    exit 77
  }
  unmount() { umount "$work/disk"; }
  extra_cleanup=unmount
  out=$work/disk/run
  status=0
  timeout --kill-after=5 120 "$launch" "$scenarios/paper-case1.yaml" --out "$out" \
    >"$work/launch.out" 2>"$work/launch.err" || status=$?
  # Case 1 writes up to 3 MB: refused before anything is written or started, with the estimate.
  ((status == 1)) || fail "the launcher exited with $status, expected 1: $(cat "$work/launch.err")"
  grep -qE "consensus-launch: not enough room for the run in $work/disk: it writes up to [0-9.]+ MB \(6 robot CSVs of 2001 rows\), 0\.[0-9] MB are free" \
    "$work/launch.err" || fail "the launcher does not refuse up front: $(cat "$work/launch.err")"
  [[ -z $(ls -A "$work/disk") ]] || fail "left on the small disk: $(ls -A "$work/disk")"
  echo "  $(cat "$work/launch.err")"
  # The same from consensus-sim.
  status=0
  timeout 60 "$sim" "$scenarios/paper-case1.yaml" --out "$out" >"$work/sim.out" 2>"$work/sim.err" || status=$?
  ((status == 1)) || fail "consensus-sim exited with $status, expected 1: $(cat "$work/sim.err")"
  grep -q "consensus-sim: not enough room for the run in $work/disk" "$work/sim.err" ||
    fail "consensus-sim does not refuse up front: $(cat "$work/sim.err")"
  [[ -z $(ls -A "$work/disk") ]] || fail "consensus-sim left on the small disk: $(ls -A "$work/disk")"
  ;;
orphans)
  timeout --kill-after=5 120 "$launch" "$work/long.yaml" --out "$out" \
    >"$work/launch.out" 2>"$work/launch.err" &
  waiter=$!
  await_rows 3 150 "$waiter"
  launcher=$(pgrep -P "$waiter" -f consensus-launch)
  children=$(pgrep -P "$launcher" | tr '\n' ' ')
  (($(wc -w <<<"$children") == 7)) || fail "expected clock + 6 agents, found: $children"
  kill -9 "$launcher"
  killed_at=$(now_ms)
  # SIGTERM lets them close their files and leave DDS cleanly, which takes up to ~2 s.
  while (($(now_ms) - killed_at < 5000)); do
    alive=$(for pid in $children; do if kill -0 "$pid" 2>/dev/null; then echo "$pid"; fi; done)
    [[ -z $alive ]] && break
    sleep 0.05
  done
  [[ -z $alive ]] || fail "children outlived the launcher by 5 s: $(ps -o pid,args -p "${alive//$'\n'/,}")"
  echo "  all 7 children gone $(($(now_ms) - killed_at)) ms after the launcher's SIGKILL"
  wait "$waiter" || true
  n=$(grep -c "robot [0-9]: interrupted (the launcher died)" "$work/launch.err" || true)
  ((n == 6)) || fail "$n of 6 agents said the launcher died: $(cat "$work/launch.err")"
  stale=$(echo "$out".partial-*)
  [[ -d $stale ]] || fail "no staging folder left by the killed launcher"
  # The next run into the same parent folder reports it (its launcher is dead) and keeps it.
  shorten "$scenarios/paper-case2-T1.yaml" "$work/short.yaml" 2.0 "[1, 2]"
  distributed "$work/short.yaml" "$work/next-run"
  grep -qF "consensus-launch: found $stale: the partial folder of a run whose process (pid $launcher) is gone" \
    "$work/next-run.log" || fail "the next run did not report $stale: $(head -n 5 "$work/next-run.log")"
  [[ -d $stale ]] || fail "the stale staging folder $stale was thrown away"
  echo "  the next run reported: $(grep -m1 'found' "$work/next-run.log")"
  ;;
clock)
  run_id=$((($$ << 16) + RANDOM + 1))
  config=$work/dds.xml
  hand_started_config "$config" "consensus-test-faults-$run_id"
  common=(--run-id "$run_id" --domain "$((1 + run_id % 200))" --dds-config "$config")
  mkdir -p "$out"
  timeout --kill-after=5 120 "$clock" "$work/long.yaml" --quiet "${common[@]}" \
    >"$work/clock.out" 2>"$work/clock.err" &
  clock_waiter=$!
  declare -A agent_pid
  for id in 1 2 3 4 5 6; do
    timeout --kill-after=5 120 "$agent" "$work/long.yaml" --id "$id" --out "$out" "${common[@]}" \
      >"$work/agent$id.out" 2>"$work/agent$id.err" &
    agent_pid[$id]=$!
  done
  await_rows 3 150 "$clock_waiter" "$out"
  kill -9 "$(pgrep -P "$clock_waiter" -f consensus-clock)"
  killed_at=$(now_ms)
  for id in 1 2 3 4 5 6; do
    status=0
    wait "${agent_pid[$id]}" || status=$?
    ((status == 1)) || fail "robot $id exited with $status, expected 1: $(cat "$work/agent$id.err")"
    grep -qE "robot $id: the clock is gone at step [0-9]+" "$work/agent$id.err" ||
      fail "robot $id does not say the clock is gone: $(cat "$work/agent$id.err")"
  done
  latency=$(($(now_ms) - killed_at))
  echo "  every agent left $latency ms after the clock's SIGKILL: $(cat "$work/agent3.err")"
  ((latency <= 3000)) || fail "the agents needed $latency ms to notice (limit 3000 ms)"
  ;;
timeout)
  shorten "$scenarios/paper-case2-T1.yaml" "$work/short.yaml" 2.0 "[1, 2]"
  reference "$work/short.yaml" "$work/ref"
  distributed "$work/short.yaml" "$out" --timeout 10000000000
  same_csvs "$work/ref" "$out" "--timeout 10000000000"
  ;;
frozen)
  timeout --kill-after=5 120 "$launch" "$work/long.yaml" --out "$out" \
    >"$work/launch.out" 2>"$work/launch.err" &
  waiter=$!
  await_rows 3 150 "$waiter"
  victim=$(pgrep -f -- "consensus-agent .*--id 3 --out $out.partial-")
  kill -STOP "$victim"
  stopped_at=$(now_ms)
  status=0
  wait "$waiter" || status=$?
  echo "  launcher exited with $status, $(($(now_ms) - stopped_at)) ms after the freeze"
  ((status == 1)) || fail "the launcher exited with $status, expected 1: $(cat "$work/launch.err")"
  grep -q "consensus-launch: run failed: the clock stopped the run: robot 3 went silent" \
    "$work/launch.err" || fail "the launcher does not blame robot 3: $(cat "$work/launch.err")"
  echo "  $(grep -m1 'consensus-launch: run failed' "$work/launch.err")"
  ;;
spawn)
  # The launcher finds its programs next to its own executable.
  mkdir -p "$work/bin"
  cp "$(dirname "$launch")"/consensus-{launch,clock,agent} "$work/bin/"
  chmod a-x "$work/bin/consensus-agent"
  status=0
  timeout --kill-after=5 60 "$work/bin/consensus-launch" "$work/long.yaml" --out "$out" \
    >"$work/launch.out" 2>"$work/launch.err" || status=$?
  ((status == 1)) || fail "the launcher exited with $status, expected 1: $(cat "$work/launch.err")"
  grep -qE "consensus-launch: cannot start robot 1: Permission denied \(EACCES\), program $work/bin/consensus-agent; stopped the 1 process\(es\) already started, no run folder kept" \
    "$work/launch.err" || fail "the launcher does not name the robot and errno: $(cat "$work/launch.err")"
  leftovers=$(find "$work" -maxdepth 1 -name 'run*')
  [[ -z $leftovers ]] || fail "left behind: $leftovers"
  (($(elapsed "$started" | cut -d. -f1) < 20)) || fail "the failed start took $(elapsed "$started") s"
  echo "  $(cat "$work/launch.err")"
  ;;
clash)
  shorten "$scenarios/paper-case2-T1.yaml" "$work/short.yaml" 2.0 "[1, 2]"
  reference "$work/short.yaml" "$work/ref"
  run_id=$((($$ << 20) + RANDOM + 1))
  tag=$(printf 'consensus-%016x' "$run_id")
  declare -A waiter
  for run in a b; do
    timeout --kill-after=5 60 "$launch" "$work/short.yaml" --out "$work/run-$run" \
      --run-id "$run_id" >"$work/$run.out" 2>"$work/$run.err" &
    waiter[$run]=$!
  done
  # Each launch reserves its own ports (PortReservation), so the two normally never meet and
  # both succeed; a process whose ports are taken names their holders; runs that meet in DDS
  # fail named (pinning).
  named=0 succeeded=0
  for run in a b; do
    status=0
    wait "${waiter[$run]}" || status=$?
    if ((status == 0)); then
      same_csvs "$work/ref" "$work/run-$run" "run $run, which succeeded despite the clash"
      succeeded=$((succeeded + 1))
      continue
    fi
    ((status == 1)) || fail "run $run exited with $status: $(cat "$work/$run.err")"
    if grep -qE "consensus-launch: run failed: .*another process is publishing as (the clock|robot [0-9]): .*pid [0-9]+ on host .*pid [0-9]+ on host .*another launch uses run id $tag" \
      "$work/$run.err"; then
      named=$((named + 1))
      echo "  run $run: $(grep -m1 -oE 'consensus-launch: run failed: .{0,120}' "$work/$run.err")..."
    elif grep -qE "cannot open DDS domain [0-9]+ as participant index [0-9]+ \(UDP ports [0-9]+ and [0-9]+; holders " \
      "$work/$run.err"; then
      named=$((named + 1))
      echo "  run $run: $(grep -m1 -oE 'consensus-(agent|clock): .{0,140}' "$work/$run.err")..."
    fi
    if [[ -f $work/run-$run/summary.json ]]; then
      grep -q '"status": *"failed"' "$work/run-$run/summary.json" ||
        fail "run $run failed, but its summary.json does not say so"
    fi
  done
  ((named >= 1 || succeeded == 2)) ||
    fail "a run failed without naming the clash: $(cat "$work/a.err" "$work/b.err")"
  ((succeeded < 2)) || echo "  both runs chose their own ports and never met: both succeeded"
  (($(elapsed "$started" | cut -d. -f1) < 20)) || fail "the clash took $(elapsed "$started") s to fail"
  ;;
*) fail "unknown mode $mode" ;;
esac
no_process_left
echo "PASS: test_distributed_faults $mode ($(elapsed "$started") s)"
