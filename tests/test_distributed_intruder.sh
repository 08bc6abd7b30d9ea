#!/bin/bash
# Trust on the wire (docs/architecture.md): a hostile local program (tests/intruder.cpp, built from the
# project's IDL) joins a running distributed run with the run's own DDS config and domain, as
# any local user can read them from ps and dds.xml, and replays each reported attack on robot
# 5's samples to robot 6 (its first out-edge in paper case 2; one sample topic per edge). Every
# attack must fail the run with a message naming it ("another process is publishing as ..."),
# no process may crash, no run may report success, and text from the intruder must never
# appear in a log as a line of its own.
# Usage: test_distributed_intruder.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR INTRUDER
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
intruder=$6

started=$(now_ms)
shorten "$scenarios/paper-case2-T1.yaml" "$work/long.yaml" 2000.0 "[1, 2, 5, 10, 20, 40]"

# attack NAME EXPECTED [early]: one run of the launcher with the intruder playing NAME; `early`
# starts it as soon as the run's config exists (before the robots are ready), otherwise once
# the clock says every robot is ready.
attack() {
  local name=$1 expected=$2 when=${3:-late} out=$work/$1 cmdline config domain status=0 i
  "$launch" "$work/long.yaml" --out "$out" --timeout 60 >"$out.out" 2>"$out.err" &
  local launcher=$!
  # The run's config and domain, from the clock's command line as ps shows it.
  for ((i = 0; i < 1000; i++)); do
    cmdline=$(pgrep -af -- "consensus-clock .*--dds-config $out" | head -n 1 || true)
    [[ -n $cmdline ]] && break
    kill -0 "$launcher" 2>/dev/null || fail "$name: the launcher ended early: $(cat "$out.err")"
    sleep 0.01
  done
  [[ -n $cmdline ]] || fail "$name: no clock process"
  # The clock's own config has its fixed participant index; the intruder takes the run's
  # dds.xml next to it (automatic index, every index as a peer), as any tool joining a run.
  config=$(dirname "$(grep -oE -- '--dds-config [^ ]+' <<<"$cmdline" | cut -d' ' -f2)")/dds.xml
  domain=$(grep -oE -- '--domain [0-9]+' <<<"$cmdline" | cut -d' ' -f2)
  loopback_only "$config"
  if [[ $when != early ]]; then
    wait_until_ready "$out.out" "$launcher" || true
  fi
  local intruder_status=0
  timeout 40 "$intruder" --dds-config "$config" --domain "$domain" --attack "$name" --robot 5 \
    --to 6 --linger 3 >"$out.intruder" 2>&1 || intruder_status=$?
  ((intruder_status < 124)) || fail "$name: the intruder itself crashed or hung ($intruder_status)"
  for ((i = 0; i < 3000; i++)); do kill -0 "$launcher" 2>/dev/null || break; sleep 0.02; done
  kill -0 "$launcher" 2>/dev/null && { kill -TERM "$launcher"; fail "$name: the run did not end"; }
  wait "$launcher" || status=$?
  ((status != 0)) || fail "$name: the run reported success despite the intruder"
  grep -q "killed by signal" "$out.err" && fail "$name: a process crashed: $(grep 'killed by signal' "$out.err")"
  grep -q "$expected" "$out.err" ||
    fail "$name: no '$expected' in the run's messages: $(tail -n 20 "$out.err"; cat "$out.intruder")"
  # Peer text is data: the intruder's newline never starts a line of the log.
  if grep -q "^consensus-clock: run complete: forged line" "$out.err" "$out.out"; then
    fail "$name: the intruder's text became a log line of its own"
  fi
  python3 - "$out" <<'PY' || fail "$name: the run folder does not say the run failed"
import json, sys
summary = json.load(open(sys.argv[1] + "/summary.json"))
assert summary["status"] == "failed", summary
PY
  echo "  $name: run failed: $(grep -m 1 -o "$expected.\{0,80\}" "$out.err")"
}

attack sample-zero "another process is publishing as robot 5" early
attack sample-next "another process is publishing as robot 5"
attack huge-count "another process is publishing as robot 5"
attack nan "another process is publishing as robot 5"
attack second-writer "another process is publishing as robot 5"
attack stop "another process is publishing as the clock"
attack progress-failed "another process is publishing as robot 5"
# Agents built before the last protocol change (topic names changed with it), and before
# protocol 4 (Hello in the default partition, not the robot's): the clock refuses their Hello,
# naming both versions. The clock runs alone, started by hand on a loopback config tagged with
# its run id; the intruder's Hello of robot 4 is the first it hears for robot 4.
version=$(sed -nE 's/^const unsigned long PROTOCOL_VERSION = ([0-9]+);.*/\1/p' "$src/idl/consensus.idl")
[[ -n $version ]] || fail "no PROTOCOL_VERSION in idl/consensus.idl"
# old_agent ATTACK PROTOCOL
old_agent() {
  local attack=$1 protocol=$2 run_id domain clock_pid status=0 t0
  t0=$(now_ms)
  run_id=$((($$ << 16) + RANDOM + 1))
  domain=$((1 + run_id % 200))
  hand_started_config "$work/$attack.xml" "$(printf 'consensus-%016x' "$run_id")"
  timeout --kill-after=5 60 "$clock" "$work/long.yaml" --quiet --run-id "$run_id" --domain "$domain" \
    --dds-config "$work/$attack.xml" --discovery-timeout 30 >"$work/$attack.out" 2>"$work/$attack.err" &
  clock_pid=$!
  timeout 40 "$intruder" --dds-config "$work/$attack.xml" --domain "$domain" --attack "$attack" \
    --robot 4 --linger 3 >"$work/$attack.intruder" 2>&1 ||
    fail "$attack: the intruder failed: $(cat "$work/$attack.intruder")"
  wait "$clock_pid" || status=$?
  ((status == 1)) || fail "$attack: the clock exited with $status, expected 1: $(cat "$work/$attack.err")"
  grep -q "robot 4 speaks protocol $protocol, the clock $version: refused" "$work/$attack.err" ||
    fail "$attack: the clock did not name protocol $protocol: $(cat "$work/$attack.err" "$work/$attack.intruder")"
  echo "  $attack: $(grep -m 1 -o "robot 4 speaks protocol.*refused" "$work/$attack.err") ($(elapsed "$t0") s)"
}
old_agent old-hello $((version - 1))
old_agent pre-partition-hello 3
echo "PASS: test_distributed_intruder ($(elapsed "$started") s)"
