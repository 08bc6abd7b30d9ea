#!/bin/bash
# One command, four machines: 24 generated robots over four network-namespace hosts, h1 (the
# clock's, where consensus-launch runs) and h2..h4 reached by real SSH (Debian's sshd in each
# namespace, keys and known_hosts made here; tests/ssh_hosts.sh). The launcher's pre-flight,
# start, watch and gathering make one run folder whose CSVs equal consensus-sim's; nothing is
# left running or lying in the hosts' temporary folders. Prints the time to "robots ready".
# Needs root, ip netns and openssh-server; otherwise skipped with status 77.
# run.mcap lists every host's robots: read by @mcap/core (tests/js), each robot's messages equal
# its CSV, and every robot, edge and /consensus channel equals consensus-sim's message for message.
# Usage: test_distributed_ssh.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR [JS_DIR]
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
source "$(dirname "${BASH_SOURCE[0]}")/namespace_hosts.sh"
source "$(dirname "${BASH_SOURCE[0]}")/ssh_hosts.sh"
js=${6:-}

require_namespace_hosts

started=$(now_ms)
prefix=cnssh$$
created=()
extra_cleanup=teardown_ssh_hosts
unset SSH_AUTH_SOCK
status=0
make_ssh_hosts "$prefix" 10.214.0 4 || status=$?
((status != 77)) || skip "openssh-server (sshd) or openssh-client is not installed"
((status != 2)) || skip "cannot create a network namespace"
((status == 0)) || fail "the ssh hosts did not come up"
echo "  4 namespace hosts with sshd up after $(elapsed "$started") s"

robots=24
scenario=$work/ssh-$robots.yaml
"$src/tools/make-scenario" --robots $robots --seed 5 --horizon 2 --out "$scenario" >/dev/null ||
  fail "make-scenario failed"
# Robots 1-6 on h1, 7-12 on h2, ...; h2..h4 reached through the test's ssh_config aliases.
python3 - "$scenario" <<'PY'
import re, sys
path = sys.argv[1]
text = open(path).read()
text = re.sub(r"(?m)^  - id: (\d+)$", lambda m: m.group(0) + "\n    host: h%d" % ((int(m.group(1)) - 1) // 6 + 1), text)
text += "hosts:\n  - {name: h1, address: 10.214.0.1}\n"
text += "".join("  - {name: h%d, address: 10.214.0.%d, ssh: h%d}\n" % (k, k, k) for k in (2, 3, 4))
text += "clock_host: h1\n"
open(path, "w").write(text)
PY
[[ $(grep -c '^    host: h[1-4]$' "$scenario") == "$robots" ]] || fail "could not assign the robots to hosts"
mkdir -m 700 "$work/tmp-h1"

reference "$scenario" "$work/ref"

out=$work/run
t0=$(now_ms)
status=0
TMPDIR=$work/tmp-h1 timeout --kill-after=5 200 ip netns exec "$prefix-h1" "$launch" "$scenario" \
  --ssh-config "$work/ssh/config" --out "$out" >"$work/run.log" 2>&1 || status=$?
((status == 0)) || fail "the one-command run exited with $status: $(tail -n 25 "$work/run.log")"
echo "  one command, 4 hosts, $robots robots: done in $(elapsed "$t0") s"
grep -q "pre-flight of 3 ssh host(s) passed" "$work/run.log" || fail "no pre-flight reported"
ready=$(grep -o "robots ready [0-9.]* s after the command" "$work/run.log") ||
  fail "no time to robots ready: $(head -n 20 "$work/run.log")"
echo "  $ready"
for k in 2 3 4; do
  grep -q "^\[h$k\] launch: run .*: 6 robot process(es) on h$k" "$work/run.log" ||
    fail "h$k did not run its 6 robots over ssh: $(grep "^\[h$k\]" "$work/run.log" | head)"
done
same_csvs "$work/ref" "$out" "$robots robots over 4 ssh hosts"
if [[ -n $js ]]; then
  # The clock's host saw its own robots only; the launcher rebuilt run.mcap from every host's
  # gathered files, keeping the clock host's events.
  node "$js/mcap_check.mjs" "$out" --ready >"$work/mcap.log" 2>&1 || fail "run.mcap: $(cat "$work/mcap.log")"
  grep -Eq "24 robots x [0-9]+ rows equal to their CSVs" "$work/mcap.log" || fail "run.mcap: $(cat "$work/mcap.log")"
  node "$js/mcap_compare.mjs" "$work/ref" "$out" --min 2 >"$work/compare.log" 2>&1 ||
    fail "run.mcap differs from consensus-sim's: $(cat "$work/compare.log")"
  echo "  run.mcap: $(tail -n 1 "$work/mcap.log"); every channel equals consensus-sim's"
fi
python3 - "$out/summary.json" <<'PY' || fail "summary.json does not list the hosts: $(cat "$out/summary.json")"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["status"] == "completed", s["status"]
hosts = {h["name"]: h for h in s["hosts"]}
assert sorted(hosts) == ["h1", "h2", "h3", "h4"], hosts
for k in range(1, 5):
    h = hosts["h%d" % k]
    assert h["robots"] == list(range(6 * k - 5, 6 * k + 1)), h
    assert h["status"] == "completed" and h["files_gathered"], h
assert hosts["h1"]["clock"] and not hosts["h2"]["clock"]
PY
for k in 1 2 3 4; do
  [[ -s $out/host-h$k.log ]] || fail "no log of h$k in the run folder"
done
grep -q "NetworkInterface address=\"10.214.0.3\"" "$out/dds-h3.xml" || fail "h3's config did not come back"
no_part_left
# The sessions were the test's own: each sshd logged a publickey login of root.
for k in 2 3 4; do
  grep -q "Accepted publickey for root" "$work/sshd-h$k.log" || fail "no key login on h$k"
done
echo "PASS: test_distributed_ssh ($(elapsed "$started") s)"
