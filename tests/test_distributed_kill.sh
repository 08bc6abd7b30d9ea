#!/bin/bash
# A robot process killed with SIGKILL mid-run (case 2, T = 1 s): the clock notices within 2 s,
# every process of the run exits, the launcher fails naming the robot, and the survivors leave
# complete files: a header, whole rows, consecutive time stamps, and robot_<id>.json with status
# "failed" and steps_done consistent with the last row.
# Usage: test_distributed_kill.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
victim=3
detect_limit_ms=2000

# paper-case2-T1 with a longer horizon: the full 40 s run takes only about a second of wall
# time, and the kill must land mid-run whatever the machine's speed. The run is killed early,
# so the horizon costs nothing.
shorten "$scenarios/paper-case2-T1.yaml" "$work/case2-T1-long.yaml" 2000.0 "[1, 2, 5, 10, 20, 40]"
scenario=$work/case2-T1-long.yaml
out=$work/run

timeout --kill-after=5 120 "$launch" "$scenario" --out "$out" >"$work/launch.out" 2>"$work/launch.err" &
launcher=$!

# The agents write into the launcher's staging folder "$out.partial-<pid of consensus-launch>"
# ($! is timeout's pid). Kill once the victim has written rows past t = 1 s, so that delayed
# samples are in use.
rows_of_victim() {
  local f
  for f in "$out".partial-*/"robot_$victim.csv"; do [[ -f $f ]] && wc -l <"$f" && return; done
  echo 0
}
for ((i = 0; i < 1500; i++)); do
  (($(rows_of_victim) > 150)) && break
  kill -0 "$launcher" 2>/dev/null || fail "the launcher ended before the kill: $(cat "$work/launch.err")"
  sleep 0.02
done
(($(rows_of_victim) > 150)) || fail "robot $victim wrote no rows past t = 1.5 s within 30 s"
staged=$(echo "$out".partial-*)

pids=$(pgrep -f -- "consensus-agent .*--id $victim --out $staged( |\$)" || true)
[[ $(wc -w <<<"$pids") == 1 ]] || fail "expected one process of robot $victim, found: '$pids'"
kill -9 "$pids"
killed_at=$(now_ms)
echo "  killed robot $victim (pid $pids) at $(elapsed "$started") s"

# The clock's verdict goes to the launcher's stderr (inherited). The processes share that file
# and write their messages in pieces, so lines can interleave: match only the part that is
# written at once. The survivors repeat the verdict, but only after the clock sent it.
verdict="robot $victim (went silent|failed)"
detected_at=
for ((i = 0; i < 1000; i++)); do
  if grep -qE "$verdict" "$work/launch.err"; then
    detected_at=$(now_ms)
    break
  fi
  kill -0 "$launcher" 2>/dev/null || break
  sleep 0.01
done
[[ -n $detected_at ]] ||
  fail "the clock never reported robot $victim: $(cat "$work/launch.err")"
latency=$((detected_at - killed_at))
echo "  the clock reported robot $victim after $latency ms: $(grep -m 1 -oE "$verdict.*" "$work/launch.err")"
# The clock says "run stopped" once its stop is acknowledged: the killed robot's reader counts
# until its participant lease expires (0.5 s after the silence verdict), so wait for it.
for ((i = 0; i < 500; i++)); do
  grep -q "consensus-clock: run stopped" "$work/launch.err" && break
  kill -0 "$launcher" 2>/dev/null || break
  sleep 0.01
done
grep -q "consensus-clock: run stopped" "$work/launch.err" || fail "the clock did not stop the run: $(cat "$work/launch.err")"
((latency <= detect_limit_ms)) || fail "the clock needed $latency ms (limit $detect_limit_ms ms)"

status=0
wait "$launcher" || status=$?
finished_at=$(now_ms)
echo "  launcher exited with $status, $((finished_at - killed_at)) ms after the kill"
((status != 0 && status != 124 && status != 137)) ||
  fail "the launcher exited with $status (0 = success, 124/137 = hung until timeout): $(cat "$work/launch.err")"
grep -q "consensus-launch: run failed: robot $victim " "$work/launch.err" ||
  fail "the launcher's failure does not name robot $victim: $(cat "$work/launch.err")"
# The launcher reaps its children before it exits, so nothing of the run may be left.
left=$(pgrep -af -- "$out" || true)
[[ -z $left ]] || fail "processes of the run outlived the launcher: $left"

# The survivors were stopped by the clock's stop message, not by the launcher's SIGTERM.
for id in 1 2 4 5 6; do
  grep -q "robot $id: stopped by the clock" "$work/launch.err" ||
    fail "robot $id was not stopped by the clock: $(cat "$work/launch.err")"
done

# The launcher keeps the partial folder under the run's name.
[[ -d $out ]] || fail "no partial run folder $out"
loopback_only "$out/dds.xml"
python3 - "$out" "$victim" <<'EOF' || fail "the survivors' files are incomplete (above)"
import csv, json, sys
out, victim = sys.argv[1], int(sys.argv[2])
step, every = 0.001, 10  # paper-case2-T1: h = 1 ms, one row per 10 steps
bad = []
for rid in (1, 2, 3, 4, 5, 6):
    if rid == victim:
        continue
    path = "%s/robot_%d.csv" % (out, rid)
    text = open(path).read()
    if not text.endswith("\n"):
        bad.append("%s: the last row is cut" % path)
    rows = list(csv.reader(text.splitlines()))
    header, data = rows[0], rows[1:]
    if header[0] != "t" or len(data) < 100:
        bad.append("%s: header %s, %d rows" % (path, header[:3], len(data)))
        continue
    for n, row in enumerate(data):
        if len(row) != len(header):
            bad.append("%s row %d: %d fields, header %d" % (path, n + 1, len(row), len(header)))
            break
        # t_k = k h is computed from k, so the text reads back as exactly that double.
        if float(row[0]) != (n * every) * step:
            bad.append("%s row %d: t = %s, expected %r" % (path, n + 1, row[0], n * every * step))
            break
    metrics = json.load(open("%s/robot_%d.json" % (out, rid)))
    last_step = (len(data) - 1) * every
    done = metrics.get("steps_done")
    if metrics.get("status") != "failed":
        bad.append("robot %d: status %r, expected 'failed'" % (rid, metrics.get("status")))
    # The row of step k is written when step k is done: k_last < steps_done <= k_last + every.
    if not (isinstance(done, int) and last_step < done <= last_step + every):
        bad.append("robot %d: steps_done %r but the last row is step %d" % (rid, done, last_step))
    print("  robot %d: %d whole rows up to t = %s, steps_done %s, status %s"
          % (rid, len(data), data[-1][0], done, metrics.get("status")))
summary = json.load(open("%s/summary.json" % out))
if summary.get("status") != "failed" or ("robot %d" % victim) not in summary.get("failure", ""):
    bad.append("summary.json: status %r, failure %r" % (summary.get("status"), summary.get("failure")))
victim_entry = [r for r in summary.get("robots", []) if r.get("id") == victim]
if not victim_entry or "did not finish" not in victim_entry[0].get("status", ""):
    bad.append("summary.json does not say robot %d left no metrics: %r" % (victim, victim_entry))
print("  summary.json: %s (%s)" % (summary.get("status"), summary.get("failure")))
for b in bad:
    print("FAIL: " + b, file=sys.stderr)
sys.exit(1 if bad else 0)
EOF

echo "PASS: test_distributed_kill ($(elapsed "$started") s, detection $latency ms)"
