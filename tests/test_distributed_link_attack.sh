#!/bin/bash
# Attacks on the link between the agents and their consensus-robot processes (docs/hardware.md,
# "Threat model and keys"), played during real runs of case 2 with link robots in lockstep:
#   hijack  another local user (a throw-away account) watches /proc/net/udp and sends torque
#           commands to every new 127.0.0.1 socket, starting before the run
#   replay  someone who reads the link traffic (a raw socket on lo) captures robot commands
#           mid-run and sends 20 of them again and 20 with a torque changed, from the agent's own
#           address
# Both need root (skipped with 77 otherwise): the run and the attacker share a network namespace
# of their own, whose lo carries this run's sockets and link only.
# Either way no robot applies a torque its agent did not command (the run completes with
# consensus-sim's bits), and the refusals are named in the live output and in summary.json.
# Usage: test_distributed_link_attack.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR CASE
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
mode=${6:?case: hijack or replay}
started=$(now_ms)
attacker=$src/tests/link_attacker.py

# What the attack made, removed by the cleanup trap: the attacker, the namespace, the account.
attacker_pid=
netns=
account=
remove_attack() {
  if [[ -n $attacker_pid ]]; then
    kill "$attacker_pid" 2>/dev/null
    wait "$attacker_pid" 2>/dev/null # userdel refuses an account that still runs a process
  fi
  [[ -z $netns ]] || ip netns del "$netns" 2>/dev/null
  [[ -z $account ]] || userdel "$account" 2>/dev/null
  return 0
}
extra_cleanup=remove_attack

# own_netns: the run (consensus-launch and its children) goes into a network namespace of this
# test's own; start the attacker with "${in_netns[@]}". The machine's lo also carries the link
# streams and sockets of other runs and tests (whose robots are numbered 1.. too): on it a sniffer
# locked onto one of them, two copies of this test replayed into the same robot, and a hijacker
# sprayed forged commands at every new loopback socket of everyone's runs.
own_netns() {
  if ((EUID != 0)); then
    echo "SKIP: $mode needs root (a network namespace of its own for the run and the attacker)"
    exit 77
  fi
  command -v ip >/dev/null || { echo "SKIP: ip (iproute2) is not installed"; exit 77; }
  netns=consensus-$mode-$$
  ip netns add "$netns" || { netns=; fail "cannot create the network namespace consensus-$mode-$$"; }
  ip -n "$netns" link set lo up || fail "cannot bring lo up in $netns"
  # distributed() runs "$launch": a wrapper that starts it inside the namespace.
  printf '#!/bin/bash\nexec ip netns exec %q %q "$@"\n' "$netns" "$launch" >"$work/launch-in-netns"
  chmod +x "$work/launch-in-netns"
  launch=$work/launch-in-netns
  in_netns=(ip netns exec "$netns")
}
own_netns

shorten "$scenarios/paper-case2-T0.02.yaml" "$work/short.yaml" 2.0 "[1, 2]"
for backend in analytic link; do
  sed -e "s/^gravity: \([0-9.]*\).*/gravity: \1\ncontrol: {mode: sampled}\nhardware: {backend: $backend}/" \
    "$work/short.yaml" >"$work/$backend.yaml"
done
reference "$work/analytic.yaml" "$work/ref"

# warned DIR REGEX: summary.json's link_warnings has a line matching REGEX; prints it.
warned() {
  python3 - "$1/summary.json" "$2" <<'PY'
import json, re, sys
s = json.load(open(sys.argv[1]))
assert s["status"] == "completed", s["status"]
hits = [w for w in s["link_warnings"] if re.fullmatch(sys.argv[2], w)]
assert hits, "no warning matches %r: %s" % (sys.argv[2], s["link_warnings"])
print("  summary.json: " + hits[0])
PY
}

case $mode in
hijack)
  as_attacker=()
  if command -v useradd >/dev/null && command -v setpriv >/dev/null; then
    account=consensus-hijack-$$
    useradd --system --no-create-home --shell /usr/sbin/nologin "$account" ||
      fail "cannot create the throw-away user $account"
    as_attacker=(setpriv --reuid="$(id -u "$account")" --regid="$(id -g "$account")" --clear-groups)
  fi
  # The script comes on stdin: the attacker cannot read this test's private work folder.
  # The system python: an interpreter under root's home is not the attacker's to run.
  "${in_netns[@]}" "${as_attacker[@]}" "$(command -v /usr/bin/python3 || command -v python3)" - hijack 25 \
    <"$attacker" >"$work/hijack.log" 2>&1 &
  attacker_pid=$!
  sleep 0.5
  kill -0 "$attacker_pid" 2>/dev/null || fail "the hijacker did not start: $(cat "$work/hijack.log")"
  distributed "$work/link.yaml" "$work/run"
  kill "$attacker_pid" 2>/dev/null || true
  wait "$attacker_pid" 2>/dev/null || true
  attacker_pid=
  same_csvs "$work/ref" "$work/run" "link run under a hijacker (${account:-this user})"
  python3 - "$work/run/summary.json" <<'PY' || fail "no robot names the hijacker's refused commands"
import json, re, sys
s = json.load(open(sys.argv[1]))
named = 0
for r in s["robots"]:
    side = r["robot_side"]
    for w in side["warnings"]:
        m = re.fullmatch(r"robot %d refused \d+ packets? from (127\.0\.0\.1:\d+) without a valid MAC" % r["id"], w)
        if m and m.group(1) != side["agent"]:
            named += 1
    assert side["accepted"] == 2000, side
assert named >= 1, [r["robot_side"]["warnings"] for r in s["robots"]]
print("  %d robot(s) named the hijacker; every robot served its own agent only, e.g.: %s"
      % (named, [w for w in s["link_warnings"] if "without a valid MAC" in w][0]))
PY
  grep -qE "^robot [0-9] refused [0-9]+ packets? from 127\.0\.0\.1:[0-9]+ without a valid MAC" "$work/run.log" ||
    fail "the live output names no refused packet: $(tail -n 20 "$work/run.log")"
  echo "  live output: $(grep -m1 -E '^robot [0-9] refused' "$work/run.log")"
  ;;
replay)
  "${in_netns[@]}" python3 "$attacker" replay 60 300 >"$work/replay.log" 2>&1 &
  attacker_pid=$!
  sleep 0.5
  kill -0 "$attacker_pid" 2>/dev/null || fail "the attacker did not start: $(cat "$work/replay.log")"
  distributed "$work/link.yaml" "$work/run"
  wait "$attacker_pid" || { attacker_pid=; fail "the attacker captured nothing: $(cat "$work/replay.log")"; }
  attacker_pid=
  echo "  $(cat "$work/replay.log")"
  read -r robot agent_at < <(sed -E 's/^replay: robot ([0-9]+), agent ([0-9.:]+),.*/\1 \2/' "$work/replay.log")
  same_csvs "$work/ref" "$work/run" "link run with 20 replayed and 20 forged commands"
  warned "$work/run" "robot $robot refused 20 packets from $agent_at that replayed earlier datagrams \(counter already seen\)" ||
    fail "the replays are not named"
  warned "$work/run" "robot $robot refused 20 packets from $agent_at without a valid MAC" ||
    fail "the forgeries are not named"
  grep -qE "^robot $robot refused 1 packet from $agent_at that replayed" "$work/run.log" ||
    fail "the live output does not name the replay: $(tail -n 20 "$work/run.log")"
  ;;
*) fail "unknown case $mode" ;;
esac
echo "PASS: test_distributed_link_attack $mode ($(elapsed "$started") s)"
