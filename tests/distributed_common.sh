# shellcheck shell=bash
# Helpers shared by the tests of the distributed runtime (tests/test_distributed_*.sh); sourced,
# not run. Every test is called as
#   test_distributed_X.sh CONSENSUS_SIM CONSENSUS_LAUNCH CONSENSUS_CLOCK CONSENSUS_AGENT SOURCE_DIR
# DDS stays on loopback: the launcher generates loopback-only configs for local runs, and the
# tests that start processes by hand write the same kind of config themselves.
set -euo pipefail

# Used by the sourcing tests (clock and agent by those that start processes by hand).
# shellcheck disable=SC2034
{
  sim=$1
  launch=$2
  clock=$3
  agent=$4
  src=$5
  scenarios=$src/launch/scenarios
}

# One work folder per test run; its path is in the command line of every process the test
# starts (scenario copies, --out, --dds-config), which is how leftovers are found.
work=$(mktemp -d /tmp/consensus-dist.XXXXXX)

fail() {
  echo "FAIL: $*" >&2
  exit 1
}

now_ms() { date +%s%3N; }

# Processes whose command line mentions the work folder (ours only: the path is unique).
our_pids() { pgrep -f -- "$work" || true; }

# Kills, by pid, whatever this test started and left running, then removes the work folder.
# Tests that need more cleanup set extra_cleanup to a function name.
extra_cleanup=
cleanup() {
  local status=$? pid
  for pid in $(our_pids); do kill -9 "$pid" 2>/dev/null || true; done
  if [[ -n $extra_cleanup ]]; then "$extra_cleanup" || true; fi
  if [[ -n ${KEEP_WORK:-} ]]; then
    echo "work folder kept (KEEP_WORK): $work" >&2
  else
    rm -rf "$work"
  fi
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT  # so that the EXIT trap also runs when the test is interrupted
trap 'exit 143' TERM

# shorten SOURCE DEST HORIZON CHECKPOINTS: a copy of a paper scenario with another horizon
# (the checkpoints must lie inside it).
shorten() {
  local source=$1 dest=$2 horizon=$3 checkpoints=$4
  sed -E -e "s/^  horizon: [0-9.]+/  horizon: $horizon/" \
    -e "s/^  checkpoints: .*/  checkpoints: $checkpoints/" "$source" >"$dest"
  grep -q "^  horizon: $horizon\$" "$dest" || fail "could not shorten $source"
}

# reference SCENARIO DIR: the in-process simulator's run folder, the ground truth.
reference() {
  timeout 120 "$sim" "$1" --out "$2" --quiet >"$2.log" 2>&1 ||
    fail "consensus-sim $1 failed: $(tail -n 5 "$2.log")"
}

# reference_completes SCENARIO DIR HORIZON: reference, which must reach t = HORIZON s.
reference_completes() {
  reference "$1" "$2"
  grep -q "completed at t = $3 s" "$2.log" || fail "reference run incomplete: $(cat "$2.log")"
}

# ran_as_processes DIR N: the run of DIR was the clock + N agent processes.
ran_as_processes() {
  grep -q "clock + $2 robot process(es)" "$1.log" ||
    fail "$(basename "$1"): not run as clock + $2 agent processes: $(head -n 3 "$1.log")"
}

# distributed SCENARIO DIR [launcher options...]: one run of consensus-launch, which must succeed.
# `timeout` bounds it; SIGTERM makes the launcher stop its children, the cleanup trap gets the
# rest.
distributed() {
  local scenario=$1 dir=$2
  shift 2
  local status=0
  timeout --kill-after=5 120 "$launch" "$scenario" --out "$dir" "$@" >"$dir.log" 2>&1 || status=$?
  ((status == 0)) ||
    fail "consensus-launch $(basename "$scenario") $* exited with $status:$(printf '\n')$(tail -n 15 "$dir.log")"
  loopback_only "$dir/dds.xml"
  process_configs_loopback_only "$dir"
}

# on_lo_with_loopback_peers CONFIG: bound to lo, multicast off, every peer 127.0.0.1:PORT.
on_lo_with_loopback_peers() {
  [[ -f $1 ]] || fail "no DDS config $1"
  grep -q '<NetworkInterface name="lo"' "$1" || fail "$1 is not bound to lo"
  grep -q '<AllowMulticast>false</AllowMulticast>' "$1" || fail "$1 allows multicast"
  grep -q '<Peer address=' "$1" || fail "$1 has no peers"
  if grep -o '<Peer address="[^"]*"' "$1" | grep -vqE '^<Peer address="127\.0\.0\.1:[0-9]+"$'; then
    fail "$1 has a peer that is not 127.0.0.1:PORT"
  fi
}

# loopback_only CONFIG: the launcher's DDS config of a local run keeps every packet on lo.
# Tools join with ephemeral ports and the run's processes (127.0.0.1:PORT) as peers.
loopback_only() {
  on_lo_with_loopback_peers "$1"
  grep -q '<ParticipantIndex>none</ParticipantIndex>' "$1" || fail "$1 has a participant index"
}

# process_configs_loopback_only DIR: the per-process configs of a local run (dds-clock.xml,
# dds-robot-<id>.xml: fixed participant index, the graph's peers) stay on lo as well, and their
# peers are loopback addresses with a port.
process_configs_loopback_only() {
  local f count=0
  for f in "$1"/dds-clock.xml "$1"/dds-robot-*.xml; do
    on_lo_with_loopback_peers "$f"
    grep -q '<ParticipantIndex>0</ParticipantIndex>' "$f" || fail "$f has no fixed index"
    grep -qE '<Base>[0-9]+</Base>' "$f" || fail "$f has no port of its own"
    count=$((count + 1))
  done
  ((count >= 2)) || fail "$1 has $count per-process DDS configs"
}

# same_csvs REFERENCE DIR WHAT: every robot_<id>.csv of the reference exists in DIR and is byte
# for byte the same, and DIR has no other robot CSV.
same_csvs() {
  local ref=$1 dir=$2 what=$3 f count=0
  for f in "$ref"/robot_*.csv; do
    [[ -f $f ]] || fail "$what: the reference $ref has no robot CSV"
    [[ -f $dir/${f##*/} ]] || fail "$what: ${f##*/} missing in $dir"
    cmp "$f" "$dir/${f##*/}" >&2 || fail "$what: ${f##*/} differs from consensus-sim's"
    count=$((count + 1))
  done
  local here
  here=$(find "$dir" -maxdepth 1 -name 'robot_*.csv' | wc -l)
  ((here == count)) || fail "$what: $dir has $here robot CSVs, the reference $count"
  echo "  $what: $count CSVs identical to consensus-sim's"
}

# wait_until_ready LOG PID: until the launcher PID logs "robots ready" (at most 30 s); returns
# 1 if the launcher ended first (callers that expect it alive fail with its log).
wait_until_ready() {
  local i
  for ((i = 0; i < 1500; i++)); do
    grep -q "robots ready" "$1" 2>/dev/null && return 0
    kill -0 "$2" 2>/dev/null || return 1
    sleep 0.02
  done
  return 0
}

# elapsed START_MS: seconds since START_MS, one decimal.
elapsed() {
  local ms=$(($(now_ms) - $1))
  printf '%d.%01d' $((ms / 1000)) $((ms % 1000 / 100))
}

# hand_started_config FILE TAG [MAX_INDEX] [LEASE_MS]: see hand_started_config.sh.
source "$(dirname "${BASH_SOURCE[0]}")/hand_started_config.sh"

# edge_messages LOG STEPS ROBOTS EDGES: the agents' CONSENSUS_TRACE lines in LOG ("robot R
# computed (writer history full F times, M sample messages, one reader each: to robot K m of up
# to b steps, ...)") name ROBOTS robots and EDGES out-edges in all, each robot's per-edge counts
# add up to its M, and every edge sent between ceil((STEPS + 1) / b) messages (its samples 0..STEPS
# in batches of at most b) and a bound that leaves room for grant pauses but not for one message
# per step on an edge of batch 5 or more. Prints each robot's line, then the sum of the writer
# history full counts as "history full: N".
edge_messages() {
  python3 - "$@" <<'PY' || fail "per-edge sample messages in $1: see above"
import math, re, sys
log, steps, robots, edges = open(sys.argv[1]).read(), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
lines = re.findall(r"robot (\d+) computed \(writer history full (\d+) times, (\d+) sample messages, "
                   r"one reader each: ([^)]*)\)", log)
assert len(lines) == robots, f"{len(lines)} of {robots} robots reported their sample messages"
seen, full = 0, 0
for robot, blocked, total, per_edge in lines:
    counts = re.findall(r"to robot (\d+) (\d+) of up to (\d+) steps", per_edge)
    assert sum(int(m) for _, m, _ in counts) == int(total), f"robot {robot}: {per_edge} != {total}"
    for to, m, b in counts:
        m, b = int(m), int(b)
        low, high = math.ceil((steps + 1) / b), (steps // b + 1) * 6 // 5 + 50
        assert low <= m <= high, f"edge {robot} -> {to}: {m} messages, batch {b} allows {low}..{high}"
    seen += len(counts)
    full += int(blocked)
    print(f"  robot {robot}: history full {blocked} times, {total} messages: {per_edge}")
assert seen == edges, f"{seen} edges reported, the scenario has {edges}"
print(f"history full: {full}")
PY
}
