#!/bin/bash
# Faults of one-command multi-host runs over real SSH (tests/ssh_hosts.sh: sshd in network
# namespaces h2, h3; the launcher runs in h1, the clock's host). Each case must end within 30 s,
# name the host and the true cause, and leave no process and no part folder on any host:
#   a wrong host key, another consensus build on a host, the remote launcher killed with SIGKILL
#   mid-run, a host's link taken down mid-run, the launching launcher killed with SIGKILL mid-run
#   (the remote sides end by themselves), a host whose sshd is not running.
# Needs root, ip netns and openssh-server; otherwise skipped with status 77.
# Usage: test_distributed_ssh_faults.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
source "$(dirname "${BASH_SOURCE[0]}")/namespace_hosts.sh"
source "$(dirname "${BASH_SOURCE[0]}")/ssh_hosts.sh"

require_namespace_hosts

started=$(now_ms)
prefix=cnsf$$
subnet=10.215.0
created=()
extra_cleanup=teardown_ssh_hosts
unset SSH_AUTH_SOCK
status=0
make_ssh_hosts "$prefix" $subnet 3 || status=$?
((status != 77)) || skip "openssh-server (sshd) or openssh-client is not installed"
((status != 2)) || skip "cannot create a network namespace"
((status == 0)) || fail "the ssh hosts did not come up"
mkdir -m 700 "$work/tmp-h1"
echo "  3 namespace hosts with sshd up after $(elapsed "$started") s"

# Case 2 at T = 1 s with a long horizon (the faults land mid-run; the run never gets far):
# robots 1-2 and the clock on h1, 3-4 on h2, 5-6 on h3.
scenario=$work/faults.yaml
shorten "$scenarios/paper-case2-T1.yaml" "$scenario" 2000.0 "[1, 2, 5, 10, 20, 40]"
sed -i -E -e 's/^  - id: ([12])$/&\n    host: h1/' -e 's/^  - id: ([34])$/&\n    host: h2/' \
  -e 's/^  - id: ([56])$/&\n    host: h3/' "$scenario"
cat >>"$scenario" <<EOF2
hosts:
  - {name: h1, address: $subnet.1}
  - {name: h2, address: $subnet.2, ssh: h2}
  - {name: h3, address: $subnet.3, ssh: h3}
clock_host: h1
EOF2

# start_run NAME [SCENARIO] [CONFIG]: the one-command run in the background (pid in run_pid).
start_run() {
  local name=$1 file=${2:-$scenario} config=${3:-$work/ssh/config}
  run_id=$((RANDOM * 32768 + RANDOM + 1))
  log=$work/$name.log
  TMPDIR=$work/tmp-h1 timeout --kill-after=5 120 ip netns exec "$prefix-h1" "$launch" "$file" \
    --ssh-config "$config" --run-id "$run_id" --out "$work/$name" >"$log" 2>&1 &
  run_pid=$!
  t_fault=$(now_ms)
}
# await_end LIMIT_S: the run ends with status 1 within LIMIT_S s of the fault.
await_end() {
  local status=0
  wait "$run_pid" || status=$?
  local took=$((($(now_ms) - t_fault)))
  ((status == 1)) || fail "$(basename "$log" .log): exited with $status, not 1: $(tail -n 15 "$log")"
  ((took <= ${1:-30} * 1000)) || fail "$(basename "$log" .log): took $took ms after the fault"
  echo "  $(basename "$log" .log): failed $((took / 1000)).$((took % 1000 / 100)) s after the fault"
}
# await_ready: until the clock reports robots ready (at most 60 s).
await_ready() {
  local i
  for ((i = 0; i < 600; i++)); do
    grep -q "robots ready" "$log" && { t_fault=$(now_ms); return 0; }
    kill -0 "$run_pid" 2>/dev/null || fail "the run ended before the fault: $(tail -n 15 "$log")"
    sleep 0.1
  done
  fail "robots not ready within 60 s: $(tail -n 15 "$log")"
}
expect() {
  grep -qF -- "$1" "$log" || fail "$(basename "$log" .log): no '$1' in: $(grep consensus-launch "$log" | tail -n 8)"
}
# settle: every process of the run gone and every part folder removed within 15 s.
settle() {
  local i
  for ((i = 0; i < 150; i++)); do
    if [[ -z $(pgrep -f -- "--run-id $run_id" || true) ]] &&
      [[ -z $(find "$work"/tmp-h* -mindepth 1 -maxdepth 1 2>/dev/null) ]]; then
      no_part_left
      return 0
    fi
    sleep 0.1
  done
  no_part_left
  fail "processes of run $run_id left: $(pgrep -af -- "--run-id $run_id")"
}

# 1. A wrong host key for h2: ssh refuses (no host-key checking is ever switched off).
other_key=$work/other_key
ssh-keygen -q -t ed25519 -N '' -f "$other_key"
sed "s|^h2,$subnet.2 .*|h2,$subnet.2 $(cut -d' ' -f1,2 "$other_key.pub")|" "$work/ssh/known_hosts" \
  >"$work/ssh/known_hosts_bad"
sed "s|$work/ssh/known_hosts\$|$work/ssh/known_hosts_bad|" "$work/ssh/config" >"$work/ssh/config_bad"
start_run wrong-key "$scenario" "$work/ssh/config_bad"
await_end 30
expect "pre-flight: host h2 ($subnet.2): cannot reach it with ssh h2: "
expect "Host key verification failed."
expect "nothing was started"
[[ ! -e $work/wrong-key ]] || fail "a refused run left a run folder"
settle

# 2. Another consensus build on h3 (a stand-in program that reports another build id).
mkdir -p "$work/other/bin"
cat >"$work/other/bin/consensus-launch" <<'EOF2'
#!/bin/sh
cat >/dev/null
echo "identity: consensus 0.1.0 (build-id 0123456789abcdef)"
EOF2
chmod +x "$work/other/bin/consensus-launch"
sed "s|ssh: h3}|ssh: h3, prefix: $work/other}|" "$scenario" >"$work/other-build.yaml"
start_run other-build "$work/other-build.yaml"
await_end 30
expect "pre-flight: host h3 ($subnet.3): consensus 0.1.0 (build-id 0123456789abcdef) there, $("$launch" --version | sed 's/^consensus-launch: //') here"
settle

# 3. The remote launcher of h3 killed with SIGKILL mid-run.
start_run remote-killed
await_ready
victim=$(pgrep -f -- "consensus-launch --remote --host h3 --run-id $run_id" || true)
[[ $(wc -w <<<"$victim") == 1 ]] || fail "expected one remote launcher on h3, found '$victim'"
kill -9 "$victim"
t_fault=$(now_ms)
await_end 30
expect "run failed: host h3 ($subnet.3) failed first: its consensus-launch died mid-run"
for ((i = 0; i < 150; i++)); do
  [[ -z $(pgrep -f -- "--run-id $run_id" || true) ]] && break
  sleep 0.1
done
[[ -z $(pgrep -f -- "--run-id $run_id" || true) ]] ||
  fail "processes of run $run_id left: $(pgrep -af -- "--run-id $run_id")"
# A part killed with SIGKILL cannot remove its folder: the next part on that host does.
killed_folder=$(find "$work/tmp-h3" -mindepth 1 -maxdepth 1)
[[ $(wc -w <<<"$killed_folder") == 1 && $(cat "$killed_folder/owner") == "$victim" ]] ||
  fail "expected the killed part's folder (owner $victim) on h3, found '$killed_folder'"
python3 - "$work/remote-killed/summary.json" <<'PY' || fail "summary.json: $(cat "$work/remote-killed/summary.json")"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["status"] == "failed" and s["failed_host"] == "h3 (10.215.0.3)", s
hosts = {h["name"]: h for h in s["hosts"]}
assert hosts["h1"]["files_gathered"] and hosts["h2"]["files_gathered"], hosts
PY
for id in 1 2 3 4; do
  [[ -s $work/remote-killed/robot_$id.csv ]] || fail "the survivors' robot_$id.csv was not gathered"
done

# 4. h3's link taken down mid-run: its ssh connection stops answering.
start_run link-down
await_ready
ip -n "$prefix-h3" link set eth0 down
t_fault=$(now_ms)
await_end 30
expect "run failed: host h3 ($subnet.3) failed first: the ssh connection ended before its part reported: Timeout, server $subnet.3 not responding."
expect "pre-flight: host h3 ($subnet.3): removed the folder of a killed part: $killed_folder"
# h3's part hears nothing from its launcher (the link is down: no end of input either) and
# ends everything by itself within a few seconds, removing its folder.
settle
ip -n "$prefix-h3" link set eth0 up

# 5. The launching launcher killed with SIGKILL mid-run: every part ends by itself.
start_run launcher-killed
await_ready
orchestrator=$(pgrep -f -- "^$launch $scenario --ssh-config" || true)
[[ $(wc -w <<<"$orchestrator") == 1 ]] || fail "expected one launching launcher, found '$orchestrator'"
kill -9 "$orchestrator"
t_fault=$(now_ms)
wait "$run_pid" || true
settle
echo "  launcher-killed: every part ended $(elapsed "$t_fault") s after the launcher's SIGKILL"

# 6. h3's sshd not running.
kill "${sshd_pids[1]}"
wait "${sshd_pids[1]}" 2>/dev/null || true
start_run no-sshd
await_end 30
expect "pre-flight: host h3 ($subnet.3): cannot reach it with ssh h3: ssh: connect to host $subnet.3 port 22: Connection refused"
settle

echo "PASS: test_distributed_ssh_faults ($(elapsed "$started") s)"
