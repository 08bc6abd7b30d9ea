#!/bin/bash
# run.mcap of a distributed run killed mid-way (docs/recording.md, "Who writes it, and why"),
# read by @mcap/core (tests/js/mcap_killed.mjs), on paper case 2 with jitter and loss (so that
# the /edge channels come from the agents' edge rows):
#   agent     robot 3 killed with SIGKILL: the launcher closes run.mcap with its summary; every
#             robot's messages are its CSV's rows, robot 3's up to where it died; /log names
#             the fault;
#   launcher  consensus-launch killed with SIGKILL: run.mcap in the staging folder has no
#             summary, the streaming reader reads it to its last complete chunk, and every
#             robot's messages there are the first rows of its CSV.
# Usage: test_recording_kill.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR JS_DIR agent|launcher
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
js=$6
mode=$7

started=$(now_ms)
# A horizon far beyond the kill, whatever the machine's speed; the run is killed early.
sed -E -e "s/^graph:.*/graph:\n  network: {jitter: {distribution: uniform, max: 0.01}, loss: {model: bernoulli, p: 0.2}}/" \
  -e 's/^  horizon: [0-9.]+/  horizon: 2000.0/' -e '/checkpoints:/d' \
  "$scenarios/paper-case2-T0.02.yaml" >"$work/long.yaml"
grep -q "horizon: 2000.0" "$work/long.yaml" && grep -q "^  network: {jitter" "$work/long.yaml" ||
  fail "could not make the long scenario"
out=$work/run
timeout --kill-after=5 120 "$launch" "$work/long.yaml" --out "$out" --ignore-check \
  >"$work/launch.out" 2>"$work/launch.err" &
runner=$!  # timeout's pid; the launcher is its child

# The agents write into the launcher's staging folder "$out.partial-<pid>-XXXXXX".
staged() { compgen -G "$out.partial-*" | head -n 1 || true; }
size_of() { [[ -f $1 ]] && stat -c %s "$1" || echo 0; }
rows_of() { [[ -f $1 ]] && wc -l <"$1" || echo 0; }
# Kill once every robot has rows past t = 5 s and run.mcap holds chunks (the launcher writes its
# open chunk at least every 2 s).
for ((i = 0; i < 3000; i++)); do
  dir=$(staged)
  if [[ -n $dir ]] && (($(rows_of "$dir/robot_3.csv") > 500)) &&
    (($(size_of "$dir/run.mcap") > 100000)); then
    break
  fi
  kill -0 "$runner" 2>/dev/null || fail "the launcher ended before the kill: $(tail -n 5 "$work/launch.err")"
  sleep 0.02
done
dir=$(staged)
[[ -n $dir ]] && (($(size_of "$dir/run.mcap") > 100000)) ||
  fail "no staging folder with a run.mcap of 100 kB within 60 s"

case "$mode" in
  agent)
    pids=$(pgrep -f -- "consensus-agent .*--id 3 --out $dir( |\$)" || true)
    [[ $(wc -w <<<"$pids") == 1 ]] || fail "expected one process of robot 3, found: '$pids'"
    kill -9 "$pids"
    echo "  killed robot 3 (pid $pids) at $(elapsed "$started") s, run.mcap at $(size_of "$dir/run.mcap") bytes"
    status=0
    wait "$runner" || status=$?
    ((status != 0 && status != 124 && status != 137)) ||
      fail "the launcher exited with $status: $(tail -n 5 "$work/launch.err")"
    [[ -f $out/run.mcap ]] || fail "no run.mcap in the partial run folder $out"
    node "$js/mcap_killed.mjs" "$out" --agent-killed 3
    ;;
  launcher)
    launcher=$(pgrep -P "$runner" -f -- "consensus-launch" || true)
    [[ $(wc -w <<<"$launcher") == 1 ]] || fail "expected one consensus-launch under timeout, found: '$launcher'"
    kill -9 "$launcher"
    echo "  killed consensus-launch (pid $launcher) at $(elapsed "$started") s, run.mcap at $(size_of "$dir/run.mcap") bytes"
    wait "$runner" || true
    # Its children get SIGTERM when it dies (PR_SET_PDEATHSIG) and stop; wait for them so that
    # the CSVs are final.
    for ((i = 0; i < 500; i++)); do
      [[ -z $(pgrep -f -- "$dir" || true) ]] && break
      sleep 0.02
    done
    left=$(pgrep -af -- "$dir" || true)
    [[ -z $left ]] || fail "processes of the run outlived the launcher by 10 s: $left"
    node "$js/mcap_killed.mjs" "$dir" --launcher-killed
    ;;
  *) fail "unknown mode $mode" ;;
esac
echo "PASS: test_recording_kill $mode ($(elapsed "$started") s)"
