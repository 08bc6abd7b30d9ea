#!/bin/bash
# Ctrl-C on the launcher mid-run: it forwards a clean stop to the clock and every agent, all of
# them close their files and exit, the launcher exits 130, and the partial run folder says why.
# Usage: test_distributed_interrupt.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
shorten "$scenarios/paper-case2-T1.yaml" "$work/case2-T1-long.yaml" 2000.0 "[1, 2, 5, 10, 20, 40]"
out=$work/run

# No `timeout` wrapper here: SIGINT must reach the launcher itself, as from a terminal.
"$launch" "$work/case2-T1-long.yaml" --out "$out" >"$work/launch.out" 2>"$work/launch.err" &
launcher=$!
wait_until_ready "$work/launch.out" "$launcher" ||
  fail "the launcher ended early: $(cat "$work/launch.err")"
sleep 0.5
kill -INT "$launcher"
interrupted=$(now_ms)
status=0
for ((i = 0; i < 500; i++)); do kill -0 "$launcher" 2>/dev/null || break; sleep 0.02; done
kill -0 "$launcher" 2>/dev/null && { kill -KILL "$launcher"; fail "the launcher ignored SIGINT for 10 s"; }
wait "$launcher" || status=$?
((status == 130)) || fail "the launcher exited with $status, expected 130: $(cat "$work/launch.err")"
grep -q "run failed: interrupted" "$work/launch.err" || fail "no 'interrupted' message: $(cat "$work/launch.err")"
[[ -z $(our_pids) ]] || fail "processes left after the launcher: $(pgrep -af -- "$work")"
[[ -d $out ]] || fail "no partial run folder $out"
python3 - "$out" <<'PY' || fail "the partial run folder is incomplete (above)"
import json, sys
out = sys.argv[1]
summary = json.load(open(out + "/summary.json"))
assert summary["status"] == "failed" and summary["failure"] == "interrupted", summary
for r in range(1, 7):
    m = json.load(open("%s/robot_%d.json" % (out, r)))
    assert m["status"] == "failed" and "interrupted" in m.get("failure", ""), m
    assert open("%s/robot_%d.csv" % (out, r)).read().endswith("\n")
PY
echo "PASS: test_distributed_interrupt (stopped $(elapsed "$interrupted") s after SIGINT," \
  "$(elapsed "$started") s in all)"
