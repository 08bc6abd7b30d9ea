#!/bin/bash
# One-command multi-host runs over real SSH (tests/ssh_hosts.sh: sshd in network namespaces; the
# launcher runs in h1, the clock's host), one case per call:
#   secure     a secure run (a lab's folder; then a CA made for the run) over h1..h3: each host
#              gets only its own participants' key material, over its ssh connection; while the
#              run is up no command line or environment on any host holds key material, every
#              path they name that leads to keys is in a folder only its owner can enter, what
#              landed on a host is 0700/0600; intruders without the right identity read nothing
#              (robot 3's identity does read its own in-edge: the control); the CSVs equal
#              consensus-sim's and everything that landed is removed at the end.
#   realtime   --realtime over h1..h3: each host's clock offset is measured over ssh and
#              reported (live and in summary.json); the namespaces share one kernel clock, so the
#              true offset is 0 and must lie within the reported bound. Then separate PCs, as
#              their clocks really differ: the sshds of h4 and h5 run in Linux time namespaces
#              whose CLOCK_MONOTONIC is shifted by -300 s and +1000 s (time_namespaces(7); a
#              real shift, not a faked report). Every process converts by the measured offset,
#              so that run completes as on one machine: offsets found within their bounds, the
#              drift over the run reported (0 within its bound), the clock's view of every
#              robot's reports and every edge's latency small (positive but for the offsets'
#              uncertainty), each robot's worst wake-up under 1 s, no late sample,
#              the CSVs consensus-sim's and the run's replay its own. Last, h6 is reached over
#              a slow link (an ssh ProxyCommand that holds every byte 50 ms): its offset is
#              known to +- 50 ms or worse, and 30 ms delays are refused naming host and edge.
#   preflight  the pre-flight refusals that had no test: a scenario that arrives changed on h3
#              (a stand-in consensus-launch there edits its stdin before the real one reads it,
#              as a corrupted transfer would) and too little free disk on h3 (its sshd runs in a
#              mount namespace of its own whose temporary folder is a 512 kB tmpfs).
# Needs root, ip netns and openssh-server; otherwise skipped with status 77.
# Usage: test_distributed_ssh_cases.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR CASE [INTRUDER SECURITY [JS_DIR]]
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
source "$(dirname "${BASH_SOURCE[0]}")/namespace_hosts.sh"
source "$(dirname "${BASH_SOURCE[0]}")/ssh_hosts.sh"
mode=${6:?case: secure, realtime or preflight}
intruder=${7:-}
security=${8:-}
js=${9:-}  # the reference readers (tests/js): the real-time case reads run.mcap with them

require_namespace_hosts

started=$(now_ms)
prefix=cnsc$$
case $mode in
secure) subnet=10.216.0 hosts=3 ;;
realtime) subnet=10.217.0 hosts=6 ;;
preflight) subnet=10.218.0 hosts=3 ;;
*) fail "unknown case $mode" ;;
esac
created=()
extra_cleanup=teardown_ssh_hosts
unset SSH_AUTH_SOCK

if [[ $mode == realtime ]]; then
  # timens.py OFFSET_NS PROGRAM...: PROGRAM in a new time namespace whose CLOCK_MONOTONIC is
  # shifted by OFFSET_NS (time_namespaces(7); util-linux's unshare takes whole seconds only).
  cat >"$work/timens.py" <<'EOF'
import ctypes, os, sys
libc = ctypes.CDLL(None, use_errno=True)
if libc.unshare(0x00000080) != 0:  # CLONE_NEWTIME: the children enter it
    sys.exit("unshare(CLONE_NEWTIME): " + os.strerror(ctypes.get_errno()))
seconds, nanoseconds = divmod(int(sys.argv[1]), 1000000000)
with open("/proc/self/timens_offsets", "w") as offsets:
    offsets.write("monotonic %d %d\n" % (seconds, nanoseconds))
child = os.fork()
if child == 0:
    os.execv(sys.argv[2], sys.argv[2:])
sys.exit(os.waitstatus_to_exitcode(os.waitpid(child, 0)[1]))
EOF
  python3 "$work/timens.py" -300000000000 /bin/true 2>/dev/null || skip "no time namespaces here"
  # PCs booted at different times: h4's CLOCK_MONOTONIC 300 s behind h1's, h5's 1000 s ahead.
  sshd_wrapper[h4]="python3 $work/timens.py -300000000000"
  sshd_wrapper[h5]="python3 $work/timens.py 1000000000000"
  # slow_proxy.py DELAY HOST PORT [AFTER]: ssh's ProxyCommand to h6, every byte held DELAY s
  # in each direction (a slow link without tc/netem), from AFTER s after its start on (0): the
  # clock probes' round trips over it are at least 2 DELAY, so h6's offset is known to no
  # better than +- DELAY.
  cat >"$work/slow_proxy.py" <<'PROXY'
import os, queue, socket, sys, threading, time
delay, host, port = float(sys.argv[1]), sys.argv[2], int(sys.argv[3])
slow_from = time.monotonic() + (float(sys.argv[4]) if len(sys.argv) > 4 else 0.0)
peer = socket.create_connection((host, port))
def relay(read, write, done):
    held = queue.Queue()
    def reader():
        while True:
            data = read()
            now = time.monotonic()
            held.put((now + (delay if now >= slow_from else 0.0), data))
            if not data:
                return
    threading.Thread(target=reader, daemon=True).start()
    while True:
        due, data = held.get()
        time.sleep(max(0.0, due - time.monotonic()))
        if not data:
            done()
            return
        write(data)
def to_peer():
    relay(lambda: os.read(0, 65536), peer.sendall, lambda: peer.shutdown(socket.SHUT_WR))
def to_ssh():
    def write(data):
        while data:
            data = data[os.write(1, data):]
    relay(lambda: peer.recv(65536), write, lambda: os._exit(0))
threading.Thread(target=to_peer, daemon=True).start()
to_ssh()
PROXY
fi
if [[ $mode == preflight ]]; then
  # h3's sessions see a 512 kB tmpfs as their temporary folder, in a mount namespace that
  # ends with its sshd (nothing is mounted where the rest of the machine sees it).
  cat >"$work/tiny-tmp.sh" <<EOF
#!/bin/sh
mount -t tmpfs -o size=512k,mode=0700 consensus-test-tiny "$work/tmp-h3" && exec "\$@"
EOF
  chmod +x "$work/tiny-tmp.sh"
  sshd_wrapper[h3]="unshare --mount --propagation private $work/tiny-tmp.sh"
fi
status=0
make_ssh_hosts "$prefix" $subnet $hosts || status=$?
((status != 77)) || skip "openssh-server (sshd) or openssh-client is not installed"
((status != 2)) || skip "cannot create a network namespace"
((status == 0)) || fail "the ssh hosts did not come up"
mkdir -m 700 "$work/tmp-h1"
echo "  $hosts namespace hosts with sshd up after $(elapsed "$started") s"
if [[ $mode == realtime ]]; then
  # h6 over the slow link (ssh_config takes the first value it finds: this block comes first),
  # and h6late, the same host over a link that turns slow (200 ms each way) 4 s after each
  # connection began.
  {
    printf 'Host h6\n  ProxyCommand python3 %s 0.05 %%h %%p\n' "$work/slow_proxy.py"
    cat "$work/ssh/config"
    sed -n '/^Host h6$/,/^Host /p' "$work/ssh/config" |
      sed -e "1i Host h6late\n  ProxyCommand python3 $work/slow_proxy.py 0.2 %h %p 4" \
        -e '/^Host h[0-9]*$/d'
  } >"$work/ssh/config.new"
  mv "$work/ssh/config.new" "$work/ssh/config"
  grep -q "^Host h6late" "$work/ssh/config" || fail "could not write h6late's ssh config"
fi

# place SOURCE DEST H_A H_B H_C: robots 1-2 (and the clock) on H_A, 3-4 on H_B, 5-6 on H_C.
place() {
  sed -E -e "s/^  - id: ([12])\$/&\n    host: $3/" -e "s/^  - id: ([34])\$/&\n    host: $4/" \
    -e "s/^  - id: ([56])\$/&\n    host: $5/" "$1" >"$2"
  {
    echo "hosts:"
    local h
    for h in "$3" "$4" "$5"; do
      if [[ $h == h1 ]]; then
        echo "  - {name: h1, address: $subnet.1}"
      else
        echo "  - {name: $h, address: $subnet.${h#h}, ssh: $h}"
      fi
    done
    echo "clock_host: $3"
  } >>"$2"
  [[ $(grep -c '^    host: h[0-9]$' "$2") == 6 ]] || fail "could not place the robots of $2"
}

# one_command NAME SCENARIO [OPTIONS...]: the one-command run from h1 in the background
# (pid in run_pid, output in $work/NAME.log, run folder $work/NAME).
one_command() {
  local name=$1 file=$2
  shift 2
  TMPDIR=$work/tmp-h1 timeout --kill-after=5 250 ip netns exec "$prefix-h1" "$launch" "$file" \
    --ssh-config "$work/ssh/config" --out "$work/$name" "$@" >"$work/$name.log" 2>&1 &
  run_pid=$!
}
# finish NAME STATUS: waits for the run, which must exit with STATUS.
finish() {
  local status=0
  wait "$run_pid" || status=$?
  ((status == $2)) || fail "$1: exited with $status, not $2: $(tail -n 20 "$work/$1.log")"
}
# settle: every process of the runs gone and every part folder removed within 15 s.
settle() {
  local i
  for ((i = 0; i < 150; i++)); do
    [[ -z $(pgrep -f -- "consensus-launch --remote" || true) ]] &&
      [[ -z $(find "$work"/tmp-h* -mindepth 1 -maxdepth 1 2>/dev/null) ]] && break
    sleep 0.1
  done
  no_part_left
}

case $mode in
secure)
  # 1. A lab's folder (consensus-security init) named in the scenario: not on any command line.
  # Long enough to be looked at while it runs (one CSV row per second).
  shorten "$scenarios/paper-case2-T1.yaml" "$work/long-plain.yaml" 2000.0 "[1, 2, 2000]"
  sed -i 's/^  every: 10 .*/  every: 1000/' "$work/long-plain.yaml"
  grep -q '^  every: 1000$' "$work/long-plain.yaml" || fail "could not thin the CSV rows"
  place "$work/long-plain.yaml" "$work/long-base.yaml" h1 h2 h3
  "$security" init "$work/long-base.yaml" --out "$work/lab" >/dev/null
  { cat "$work/long-base.yaml"; printf 'security:\n  enabled: true\n  dir: %s\n' "$work/lab"; } \
    >"$work/long.yaml"
  reference "$work/long-plain.yaml" "$work/long.ref"
  export XDG_RUNTIME_DIR=$work/runtime
  mkdir -m 700 "$XDG_RUNTIME_DIR"
  t0=$(now_ms)
  one_command labrun "$work/long.yaml"
  wait_until_ready "$work/labrun.log" "$run_pid" || fail "the secure run ended early: $(tail -n 20 "$work/labrun.log")"
  echo "  secure run over 3 hosts, robots ready after $(elapsed "$t0") s"

  # Intruders from h1 with the run's own DDS config: unauthenticated, and robot 3's identity on
  # an edge not its own, read nothing of robot 5's samples to robot 6; robot 3's identity on its
  # own in-edge 5 -> 3 does receive (so the probes could see samples).
  config=$(find "$work/tmp-h1" -path '*/run/dds-h1.xml' | head -n 1)
  [[ -n $config ]] || fail "no dds-h1.xml of the running run on h1"
  cp "$config" "$work/intruder-dds.xml"
  domain=$(pgrep -af -- "consensus-clock .*--domain" | grep -F -- "$work" | grep -oE -- '--domain [0-9]+' | head -n 1 | cut -d' ' -f2)
  [[ -n $domain ]] || fail "no domain on the clock's command line"
  probe() {
    local name=$1 attack=$2 to=$3
    shift 3
    timeout 40 ip netns exec "$prefix-h1" "$intruder" --dds-config "$work/intruder-dds.xml" \
      --domain "$domain" --attack "$attack" --robot 5 --to "$to" --linger 3 "$@" \
      >"$work/probe.$name" 2>&1 &
  }
  probe unauth secure-read 6
  p1=$!
  probe robot3-other secure-read 6 --security "$work/lab" --as robot_3
  p2=$!
  probe robot3-own secure-read 3 --security "$work/lab" --as robot_3
  p3=$!
  # (the probes listen for 3 s while the checks below look at the hosts)

  # What landed on each host: its part folder (0700) holds security/ (0700) with exactly its
  # own participants' files (0600), never the CA key.
  for k in 1 2 3; do
    part=$(find "$work/tmp-h$k" -mindepth 1 -maxdepth 1 -name 'consensus-part-*')
    [[ $(wc -w <<<"$part") == 1 ]] || fail "expected one part folder on h$k, found '$part'"
    material=$part/security
    [[ -d $material ]] || fail "no security material on h$k ($part)"
    [[ $(stat -c %a "$part") == 700 && $(stat -c %a "$material") == 700 ]] ||
      fail "h$k: $(stat -c '%a %n' "$part" "$material"), not 700"
    loose=$(find "$material" -type f ! -perm 600)
    [[ -z $loose ]] || fail "h$k: files not 0600: $(stat -c '%a %n' $loose)"
    got=$(find "$material" -type f -printf '%f\n' | sort | tr '\n' ' ')
    first=$((2 * k - 1))
    second=$((2 * k))
    names="robot_$first robot_$second"
    ((k > 1)) || names+=" clock"
    expected=$(for n in $names; do printf '%s\n' "$n.cert.pem" "$n.key.pem" "$n.permissions.p7s" "$n.permissions.xml"; done
      printf '%s\n' ca.pem governance.p7s)
    expected=$(sort <<<"$expected" | tr '\n' ' ')
    [[ $got == "$expected" ]] || fail "h$k received '$got', expected its own share '$expected'"
    for id in $first $second; do
      cmp -s "$material/robot_$id.key.pem" "$work/lab/robot_$id.key.pem" ||
        fail "h$k: robot_$id's key differs from the lab's"
    done
    echo "  h$k: its own share only ($(wc -w <<<"$got") files, 0600 in 0700 folders, no ca.key)"
  done

  # ps on every host: no key material in any command line; every path named that leads to a
  # key is inside a folder others cannot enter. Environments too (/proc/PID/environ).
  mkdir -m 700 "$work/keys"
  cp "$work"/lab/*.key* "$work/keys/"
  {
    echo "PRIVATE KEY"
    grep -hv -- "-----" "$work"/keys/* | awk 'length >= 16'
  } >"$work/patterns"
  grep -qF -f "$work/patterns" "$work/lab/robot_3.key.pem" || fail "the scan misses a key file"
  printf 'X=%s\0' "$(sed -n 2p "$work/lab/robot_3.key.pem")" >"$work/fake-environ"
  grep -aqF -f "$work/patterns" "$work/fake-environ" || fail "the scan misses a key line in an environment"
  scanned=0
  for k in 1 2 3; do
    ip netns exec "$prefix-h$k" ps -eo pid=,args= >"$work/ps-h$k"
    if grep -F -f "$work/patterns" "$work/ps-h$k"; then fail "ps on h$k shows key material"; fi
    # The run's own processes (the test's probes, with the lab's folder, are not of the run).
    grep -E -- "consensus-(launch|clock|agent)|$work" "$work/ps-h$k" | grep -v consensus-intruder \
      >"$work/ps-run-h$k" || true
    scanned=$((scanned + $(wc -l <"$work/ps-run-h$k")))
  done
  ((scanned >= 3 * 10)) || fail "ps shows only $scanned lines of the run's processes on 3 hosts"
  grep -q -- "consensus-launch.* --remote --host.* --security-stdin" "$work/ps-run-h2" ||
    fail "no part took its material from stdin: $(grep -- --remote "$work/ps-run-h2")"
  grep -qE -- "$work/lab( |/|\$)" "$work"/ps-run-h* && fail "a command line names the lab folder (it holds ca.key)"
  exposed=0
  while read -r pid args; do
    for word in $args; do
      [[ $word == /* && -e $word ]] || continue
      keys=$( (find "$word" -maxdepth 1 -name '*.key*' 2>/dev/null || true) | head -n 1)
      [[ -n $keys ]] || continue
      exposed=$((exposed + 1))
      dir=$(dirname "$keys")
      [[ $(($(stat -c '0%a' "$dir") & 077)) == 0 && $(stat -c %u "$dir") == "$EUID" ]] ||
        fail "pid $pid names $word, whose keys are in $dir ($(stat -c %a "$dir")): others can enter"
      parent=$(dirname "$dir")
      [[ $(($(stat -c '0%a' "$parent") & 077)) == 0 ]] || fail "$parent is open to others"
    done
    if holds=$(grep -aF -f "$work/patterns" "/proc/$pid/environ" 2>/dev/null); then
      fail "the environment of pid $pid holds key material: $holds"
    fi
  done < <(cat "$work"/ps-run-h*)
  ((exposed >= 7)) || fail "expected the 6 agents and the clock to name their material folders, found $exposed"
  echo "  ps -eo args on 3 hosts: $scanned lines of the run, no key material; the $exposed key paths named are in 0700 folders"

  for p in $p1 $p2 $p3; do wait "$p" || fail "a probe failed: $(tail -n 3 "$work"/probe.*)"; done
  # The run outlived the probes: their zero samples are not those of a run that had ended.
  kill -0 "$run_pid" 2>/dev/null || fail "the secure run ended before the probes did"
  result() { grep -oE "received [0-9]+ samples, wrote [0-9]+, matched [0-9]+" "$work/probe.$1" || fail "probe $1 printed no result: $(cat "$work/probe.$1")"; }
  for name in unauth robot3-other; do
    r=$(result $name)
    [[ $r =~ ^received\ 0\ samples,\ wrote\ [0-9]+,\ matched\ 0$ ]] || fail "$name: $r"
    echo "  intruder $name: $r"
  done
  grep -q "refused: the sample topic of edge 5 -> 6: .*Not Allowed By Security" "$work/probe.robot3-other" ||
    fail "robot 3's identity was allowed the topic of edge 5 -> 6: $(cat "$work/probe.robot3-other")"
  r=$(result robot3-own)
  [[ $r =~ ^received\ ([0-9]+) ]] && ((BASH_REMATCH[1] > 0)) ||
    fail "robot 3's identity received nothing on its own in-edge 5 -> 3 across hosts ($r)"
  echo "  control, robot 3's identity on its own in-edge 5 -> 3 (h3 -> h2): $r"
  # Writers (a group of their own: readers of the probes would match them): unauthenticated,
  # robot 3's identity forging robot 5's samples on 5 -> 3 (which it may only read) and a
  # claim of robot 5 in robot 5's partition. No reader of the run matches any of them.
  probe unauth-write secure-write 6
  p1=$!
  probe robot3-write secure-write 3 --security "$work/lab" --as robot_3
  p2=$!
  probe robot3-claim secure-claim 6 --security "$work/lab" --as robot_3
  p3=$!
  for p in $p1 $p2 $p3; do wait "$p" || fail "a probe failed: $(tail -n 3 "$work"/probe.*)"; done
  kill -0 "$run_pid" 2>/dev/null || fail "the secure run ended before the writing probes did"
  for name in unauth-write robot3-write robot3-claim; do
    r=$(result $name)
    [[ $r =~ ^received\ 0\ samples,\ wrote\ [0-9]+,\ matched\ 0$ ]] || fail "$name: $r"
    echo "  intruder $name: $r"
  done
  grep -q "refused: a writer of robot 5's samples (edge 5 -> 3): .*Not Allowed By Security" "$work/probe.robot3-write" ||
    fail "robot 3's identity was allowed a writer of robot 5's samples: $(cat "$work/probe.robot3-write")"
  for what in Hello Progress; do
    grep -q "refused: a $what writer in robot 5's partition: .*Not Allowed By Security" "$work/probe.robot3-claim" ||
      fail "robot 3's identity was allowed a $what writer in robot 5's partition: $(cat "$work/probe.robot3-claim")"
  done


  finish labrun 0
  for k in 1 2 3; do
    grep -q "^\[h$k\] launch: run .*, secure" "$work/labrun.log" || fail "h$k's part was not secure: $(grep "^\[h$k\] launch" "$work/labrun.log")"
  done
  same_csvs "$work/long.ref" "$work/labrun" "secure over 3 ssh hosts, a lab's folder ($(elapsed "$t0") s)"
  if grep -rlE "PRIVATE KEY|BEGIN CERTIFICATE" "$work/labrun/" "$work/labrun.log"; then fail "key material in the run folder"; fi
  settle
  echo "  every part folder, with its keys, removed at the end"

  # Fail closed before anything starts: the launcher checks the lab's folder for every
  # participant of every host (a key others may read, a missing key).
  cp -a "$work/lab" "$work/openkey" && chmod 644 "$work/openkey/robot_4.key.pem"
  cp -a "$work/lab" "$work/nokey" && rm "$work/nokey/robot_6.key.pem"
  for bad in openkey:"robot_4.key.pem is readable by others" nokey:"has no private key of robot_6"; do
    folder=${bad%%:*}
    sed "s|^  dir: .*|  dir: $work/$folder|" "$work/long.yaml" >"$work/$folder.yaml"
    one_command "refused-$folder" "$work/$folder.yaml"
    finish "refused-$folder" 1
    grep -q "secure run refused: .*${bad#*:}" "$work/refused-$folder.log" ||
      fail "$folder: no '${bad#*:}' in: $(cat "$work/refused-$folder.log")"
    grep -q "pre-flight of" "$work/refused-$folder.log" && fail "$folder: the hosts were contacted"
    [[ ! -e $work/refused-$folder ]] || fail "$folder: a refused run left a run folder"
    echo "  refused before any host was contacted: $(grep -o 'secure run refused: .\{0,90\}' "$work/refused-$folder.log")"
  done
  settle

  # 2. No folder given: the launcher makes a CA for this run on h1 and removes it afterwards.
  shorten "$scenarios/paper-case2-T1.yaml" "$work/short-plain.yaml" 10.0 "[1, 2, 10]"
  place "$work/short-plain.yaml" "$work/short.yaml" h1 h2 h3
  reference "$work/short-plain.yaml" "$work/short.ref"
  one_command percall "$work/short.yaml" --secure
  finish percall 0
  grep -q "^\[h3\] launch: run .*, secure" "$work/percall.log" || fail "h3's part was not secure"
  same_csvs "$work/short.ref" "$work/percall" "secure over 3 ssh hosts, a CA made for the run"
  leftover=$(find "$XDG_RUNTIME_DIR" -mindepth 1 -not -path "$XDG_RUNTIME_DIR/consensus-dds-ports*" | head -n 3)
  [[ -z $leftover ]] || fail "the launcher left the run's CA behind: $leftover"
  settle
  ;;

realtime)
  # Case 2 as a 1 kHz sampled-data run with 150 ms delays (tests/test_distributed_realtime.sh).
  realtime_scenario() {
    shorten "$scenarios/paper-case2-T0.02.yaml" "$1" "$2" "[1, 2]"
    sed -i -e "s/^gravity: \([0-9.]*\).*/gravity: \1\ncontrol: {mode: sampled}\nhardware: {backend: analytic}/" \
      -e "s/^  delay: 0.02/  delay: $3/" "$1"
    grep -q "^  delay: $3\$" "$1" || fail "could not set the delay of $1"
  }
  realtime_scenario "$work/rt-plain.yaml" 3.0 0.15
  place "$work/rt-plain.yaml" "$work/rt.yaml" h1 h2 h3
  reference "$work/rt-plain.yaml" "$work/rt.ref"
  # offset_of LOG HOST: "OFFSET_MS UNCERTAINTY_MS" as the live output printed them.
  offset_of() {
    sed -nE "s/^launch: clock offset of host $2 against h1: ([+-][0-9.]+) ms ± ([0-9.]+) ms .*/\1 \2/p" "$1"
  }
  # within_bound LOG HOST INJECTED_MS: the measured offset contains the injected one.
  within_bound() {
    local offset bound
    read -r offset bound <<<"$(offset_of "$1" "$2")"
    [[ -n $bound ]] || fail "no clock offset of $2 reported: $(grep '^launch' "$1")"
    python3 -c 'import sys; o, b, i = map(float, sys.argv[1:]); sys.exit(0 if abs(o - i) <= b + 0.001 and b < 50 else 1)' \
      "$offset" "$bound" "$3" || fail "$2: offset $offset ms ± $bound ms does not contain the injected $3 ms"
    echo "  $2 (CLOCK_MONOTONIC shifted by $3 ms): measured $offset ms ± $bound ms"
  }
  for attempt in 1 2 3; do
    one_command rt$attempt "$work/rt.yaml" --realtime
    finish rt$attempt 0
    for k in 2 3; do
      read -r offset bound <<<"$(offset_of "$work/rt$attempt.log" h$k)"
      [[ -n $bound ]] || fail "no clock offset of h$k reported: $(grep '^launch' "$work/rt$attempt.log")"
      # One kernel clock: the true offset is 0 and must lie within the measured bound.
      python3 -c 'import sys; o, b = map(float, sys.argv[1:]); sys.exit(0 if abs(o) <= b + 0.001 and b < 50 else 1)' \
        "$offset" "$bound" || fail "h$k: offset $offset ms ± $bound ms does not contain 0"
      echo "  h$k: clock offset ${offset} ms ± ${bound} ms (the true offset is 0)"
    done
    python3 - "$work/rt$attempt/summary.json" <<'PY' || fail "summary.json lacks the clock offsets: $(cat "$work/rt$attempt/summary.json")"
import json, sys
s = json.load(open(sys.argv[1]))
hosts = {h["name"]: h for h in s["hosts"]}
assert hosts["h1"]["clock_offset"] == {"clock_id": "CLOCK_MONOTONIC", "against": "h1",
                                       "offset_s": 0.0, "uncertainty_s": 0.0}, hosts["h1"]
for name in ("h2", "h3"):
    c = hosts[name]["clock_offset"]
    assert c["clock_id"] == "CLOCK_MONOTONIC" and c["against"] == "h1" and c["rounds"] == 8, c
    assert abs(c["offset_s"]) <= c["uncertainty_s"] and 0 < c["round_trip_s"] == 2 * c["uncertainty_s"], c
    # CLOCK_REALTIME, stamped next to it in the same round: one kernel clock too.
    assert abs(c["realtime_offset_s"]) <= c["uncertainty_s"] + 5e-5, c
assert s["clock_offset_warnings"] == [], s["clock_offset_warnings"]
assert s["status"] == "completed", s["status"]
PY
    grep -q "^\[h3\] launch: run .*, real time" "$work/rt$attempt.log" || fail "h3's part did not run in real time"
    echo "  with 8 clock probes per host: $(grep -o 'pre-flight of 2 ssh host(s) passed in [0-9.]* s' "$work/rt$attempt.log")"
    late=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["realtime"]["late_samples"])' "$work/rt$attempt/summary.json")
    if ((late == 0)); then
      same_csvs "$work/rt.ref" "$work/rt$attempt" "real time over 3 ssh hosts, no sample late (attempt $attempt)"
      break
    fi
    echo "  attempt $attempt: $late late samples under this load; the bits may differ, once more"
    ((attempt < 3)) || fail "real time over ssh hosts: late samples in all 3 attempts"
  done
  settle

  # Separate PCs: h4's CLOCK_MONOTONIC is 300 s behind h1's, h5's 1000 s ahead (their sshds'
  # time namespaces). Every process there converts by the measured offset, so the run goes
  # as on one machine: it completes, the offsets found are the shifts, the clock sees each
  # remote robot's reports a small time after their sending (not -300 s or +1000 s; below 0
  # by no more than the offset's uncertainty), the edges' latencies are small in the same
  # sense, every robot wakes for its deadlines, no sample is late (as in the run over
  # h1..h3 above) and the run's replay in consensus-sim gives its CSVs.
  sed "s/^output:.*/output:\n  network_trace: true/" "$work/rt-plain.yaml" >"$work/pcs-plain.yaml"
  grep -q '^  network_trace: true$' "$work/pcs-plain.yaml" || fail "could not add network_trace"
  place "$work/pcs-plain.yaml" "$work/pcs.yaml" h1 h4 h5
  for attempt in 1 2 3; do
    one_command pcs$attempt "$work/pcs.yaml" --realtime --per-robot
    finish pcs$attempt 0
    within_bound "$work/pcs$attempt.log" h4 -300000
    within_bound "$work/pcs$attempt.log" h5 1000000
    if grep -q "warning: real time" "$work/pcs$attempt.log"; then
      fail "offsets known to a fraction of a millisecond were warned about: $(grep 'warning: real time' "$work/pcs$attempt.log")"
    fi
    python3 - "$work/pcs$attempt/summary.json" "$work/pcs$attempt.log" <<'PY' || fail "the run across shifted clocks: $(grep -E '^launch|consensus-launch' "$work/pcs$attempt.log")"
import json, os, re, sys
s = json.load(open(sys.argv[1]))
assert s["status"] == "completed", s["status"]
hosts = {h["name"]: h for h in s["hosts"]}
for name, shift in (("h4", -300.0), ("h5", 1000.0)):
    c = hosts[name]["clock_offset"]
    assert abs(c["offset_s"] - shift) <= c["uncertainty_s"] + 1e-6, c
    # The namespaces share one kernel clock: the true drift is 0, within the measured bound.
    d = c["drift"]
    assert d["probes"] >= 1 and abs(d["change_s"]) <= d["change_uncertainty_s"] + 1e-6, d
    assert abs(d["end_offset_s"] - shift) <= d["end_uncertainty_s"] + 1e-6, d
assert s["clock_offset_warnings"] == [], s["clock_offset_warnings"]
host_of = {r: h["name"] for h in s["hosts"] for r in h["robots"]}
# Each robot_<id>.json says its instants are on h1's clock, through the offset measured for
# its host as the agent was given it (whole nanoseconds: the offset rounded, the uncertainty
# rounded up); h1's own robots apply none.
for robot in s["robots"]:
    c = hosts[host_of[robot["id"]]]["clock_offset"]
    tb = json.load(open(os.path.join(os.path.dirname(sys.argv[1]), "robot_%d.json" % robot["id"])))["realtime"]["time_base"]
    assert tb["clock"] == "CLOCK_MONOTONIC of the clock's host", (robot["id"], tb)
    if host_of[robot["id"]] == "h1":
        assert not tb["measured_offset"] and tb["offset_s"] == 0 and tb["uncertainty_s"] == 0, (robot["id"], tb)
    else:
        assert tb["measured_offset"] and abs(tb["offset_s"] - c["offset_s"]) <= 1e-9, (robot["id"], tb, c)
        assert c["uncertainty_s"] - 1e-12 <= tb["uncertainty_s"] <= c["uncertainty_s"] + 1e-9, (robot["id"], tb, c)
print("  robot_<id>.json time bases: " + ", ".join(
    "%d %+.6f s ± %.6f ms" % (r["id"], t["offset_s"], 1e3 * t["uncertainty_s"])
    for r in s["robots"]
    for t in [json.load(open(os.path.join(os.path.dirname(sys.argv[1]), "robot_%d.json" % r["id"])))["realtime"]["time_base"]]))
# A latency across hosts is the receive instant minus the send stamp, each converted by its
# host's measured offset, so it is off by at most the two offsets' uncertainties: a little
# below 0 is possible (a +-0.6 ms offset and a 0.1 ms latency), hundreds of seconds are not.
uncertainty = {r["id"]: json.load(open(os.path.join(os.path.dirname(sys.argv[1]), "robot_%d.json" % r["id"])))
               ["realtime"]["time_base"]["uncertainty_s"] for r in s["robots"]}
for robot in s["robots"]:
    for e in robot["realtime"]["edges"]:
        lat = e["latency"]
        slack = uncertainty[robot["id"]] + uncertainty[e["from"]] + 1e-9
        assert -slack < lat["p50_s"] < 0.15 and -slack < lat["max_s"] < 1.0, (robot["id"], e, slack)
# The clock's view (per robot, the least of its receive time minus Progress.sent_ns).
seen = {}
for line in open(sys.argv[2]):
    m = re.match(r"\[h1\] clock:   robot (\d): .*report latency (-?[0-9.]+) ms", line)
    if m:
        seen[int(m.group(1))] = float(m.group(2))
assert sorted(seen) == [1, 2, 3, 4, 5, 6], seen
for robot, ms in seen.items():
    # Off by at most the robot's host's offset uncertainty (the log rounds to 1 us).
    assert -1e3 * uncertainty[robot] - 0.001 < ms < 100, (robot, host_of[robot], ms, uncertainty[robot])
rt = s["realtime"]
print("  across shifted clocks: the clock sees robots 3-6 at %s ms; %d late samples, %d of %d cycles missed"
      % (", ".join("%.3f" % seen[r] for r in (3, 4, 5, 6)), rt["late_samples"], rt["deadline_misses"], rt["cycles"]))
# A start instant taken on the wrong clock never starts (+1000 s) or starts 300 s late, so
# that every cycle of that robot wakes hundreds of seconds after its deadline and misses it.
# How many cycles a loaded machine misses is the load's doing (bench/bench_realtime.sh
# measures it on an idle one), not the clocks': each robot's worst wake-up is what is checked.
for robot in s["robots"]:
    r = robot["realtime"]
    assert r["cycles"] > 0 and r["deadline_misses"] < r["cycles"], (robot["id"], r)
    assert r["wake_latency"]["max_s"] < 1.0, (robot["id"], host_of[robot["id"]], r["wake_latency"])
print("  worst wake-up after a deadline per robot: " + ", ".join(
    "%d %.3f ms" % (r["id"], 1e3 * r["realtime"]["wake_latency"]["max_s"]) for r in s["robots"]))
PY
    if [[ -n $js ]]; then
      # run.mcap, rebuilt from the three hosts' files, holds every robot, and each edge the
      # latency of the sample used at each row, as network.csv has it: milliseconds, not the
      # hosts' -300 s or +1000 s (a little below 0 at most, within the offsets' uncertainty).
      node "$js/mcap_check.mjs" "$work/pcs$attempt" --log-clock wall --edges-at receiver --step 0.001 \
        --latency 1.0 --latency-floor 0.005 --ready >"$work/pcs$attempt.mcap.log" 2>&1 ||
        fail "run.mcap across shifted clocks: $(cat "$work/pcs$attempt.mcap.log")"
      grep -E "measured_latency|robots x" "$work/pcs$attempt.mcap.log" | sed 's/^/  /'
    fi
    grep -E "^launch: clock drift of host h[45] against h1 over the run: [+-][0-9.]+ ms ± [0-9.]+ ms in [0-9.]+ s \([+-][0-9.]+ ppm ± [0-9.]+ ppm; [0-9]+ probes over its connection\)" "$work/pcs$attempt.log" | sed 's/^/  /'
    [[ $(grep -c "^launch: clock drift of host h[45] against h1 over the run" "$work/pcs$attempt.log") == 2 ]] ||
      fail "no drift reported for h4 and h5: $(grep '^launch' "$work/pcs$attempt.log")"
    sed -e "s|^graph:.*|graph:\n  network: {trace: pcs$attempt}|" -e '/^  network_trace: true$/d' \
      "$work/pcs.yaml" >"$work/pcs-replay$attempt.yaml"
    grep -q "network: {trace: pcs$attempt}" "$work/pcs-replay$attempt.yaml" || fail "could not write the replay scenario"
    reference "$work/pcs-replay$attempt.yaml" "$work/pcs-replayed$attempt"
    same_csvs "$work/pcs$attempt" "$work/pcs-replayed$attempt" "the replay of the run across shifted clocks"
    late=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["realtime"]["late_samples"])' "$work/pcs$attempt/summary.json")
    if ((late == 0)); then
      same_csvs "$work/rt.ref" "$work/pcs$attempt" "real time across clocks 300 s behind and 1000 s ahead"
      break
    fi
    echo "  attempt $attempt: $late late samples under this load; once more"
    ((attempt < 3)) || fail "real time across shifted clocks: late samples in all 3 attempts"
    settle
  done
  settle

  # The rule stays: h6 is reached over a slow link (50 ms each way), so its offset is known
  # to no better than +- 50 ms, and 30 ms delays are refused naming the host, the edge and the
  # figures; nothing starts.
  realtime_scenario "$work/tight-plain.yaml" 3.0 0.03
  place "$work/tight-plain.yaml" "$work/tight.yaml" h1 h2 h6
  one_command tight "$work/tight.yaml" --realtime
  finish tight 1
  read -r offset bound <<<"$(offset_of "$work/tight.log" h6)"
  [[ -n $bound ]] || fail "no clock offset of h6 reported: $(tail -n 8 "$work/tight.log")"
  python3 -c 'import sys; o, b = map(float, sys.argv[1:]); sys.exit(0 if abs(o) <= b + 0.001 and b >= 50 else 1)' \
    "$offset" "$bound" || fail "h6 over the slow link: offset $offset ms ± $bound ms (0 within a bound of 50 ms or more expected)"
  grep -qE "pre-flight: real time refused: host h6's clock offset against h1's \(the clock's\) is known to ± [0-9.]+ ms: a sample on edge [0-9] -> [0-9] \((h6 -> h[12]|h[12] -> h6), 30 steps of 1.000 ms = 30.000 ms to arrive\) may lose up to [0-9.]+ ms of that to the clocks, so every sample on it may be late by the clocks alone" "$work/tight.log" ||
    fail "no refusal naming h6, the edge and the figures: $(grep consensus-launch "$work/tight.log")"
  grep -q "nothing was started (the hosts' clock offsets are not known well enough" "$work/tight.log" || fail "no summary of the refusal"
  [[ ! -e $work/tight ]] || fail "a refused run left a run folder"
  echo "  h6 over a slow link: offset ${offset} ms ± ${bound} ms, refused: $(grep -m 1 -o 'real time refused: .\{0,120\}' "$work/tight.log")..."
  settle

  # While it runs: h6's link turns slow (200 ms each way) 4 s after the connection began
  # (after the pre-flight, which passes). Once the launcher's last 8 probes all came over the
  # slow link, h6's offset is known to no better than +- 200 ms, which the 150 ms edges cannot
  # afford: the run fails about 8 s after the slowdown, naming h6, instead of going on with
  # samples it cannot vouch for. (A busy host's answers are late too, tens of ms under this
  # load: the 150 ms edges leave room for that on h2.)
  shorten "$work/rt-plain.yaml" "$work/late-plain.yaml" 40.0 "[1, 2, 40]"
  place "$work/late-plain.yaml" "$work/late.yaml" h1 h2 h6
  sed -i 's/ssh: h6}/ssh: h6late}/' "$work/late.yaml"
  grep -q 'ssh: h6late}' "$work/late.yaml" || fail "could not point h6 at h6late"
  t0=$(now_ms)
  one_command late "$work/late.yaml" --realtime
  finish late 1
  grep -qE "host h6 \($subnet\.6\) failed: real time: its clock's conversion is no longer good enough \(drift or a slower connection\): host h6's clock offset moved by [+-][0-9.]+ ms in [0-9.]+ s \(known to ± [0-9.]+ ms now\): a sample on edge" "$work/late.log" ||
    fail "no failure naming h6's clock conversion: $(grep -E '^launch|consensus-launch' "$work/late.log")"
  python3 - "$work/late/summary.json" <<'PY' || fail "the failed run's summary: $(cat "$work/late/summary.json")"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["status"] == "failed" and s["failed_host"].startswith("h6 "), s
d = {h["name"]: h for h in s["hosts"]}["h6"]["clock_offset"]["drift"]
# The rule that failed it: |change| + the uncertainty now reached the 150 ms edge.
assert d["probes"] >= 8 and abs(d["change_s"]) + d["end_uncertainty_s"] >= 0.15, d
PY
  echo "  h6's link slowed mid-run: failed after $(elapsed "$t0") s: $(grep -m 1 -o "its clock's conversion .\{0,100\}" "$work/late.log")..."
  settle
  ;;

preflight)
  scenario_plain=$work/plain.yaml
  shorten "$scenarios/paper-case2-T1.yaml" "$scenario_plain" 1.0 "[0.5, 1]"
  place "$scenario_plain" "$work/s.yaml" h1 h2 h3
  # 1. The scenario arrives changed on h3: a stand-in consensus-launch there edits its stdin
  # and hands it to the real one (same build, so only the hash can differ).
  mkdir -p "$work/mangle/bin"
  cat >"$work/mangle/bin/consensus-launch" <<EOF
#!/bin/sh
# Test stand-in: a transfer that changed the scenario on its way (one horizon digit).
sed 's/^  horizon: 1.0\$/  horizon: 2.0/' | exec "$launch" "\$@"
EOF
  chmod +x "$work/mangle/bin/consensus-launch"
  sed "s|ssh: h3}|ssh: h3, prefix: $work/mangle}|" "$work/s.yaml" >"$work/changed.yaml"
  one_command changed "$work/changed.yaml"
  finish changed 1
  here=$(sha256sum <"$work/changed.yaml" | cut -d' ' -f1)
  there=$(sed 's/^  horizon: 1.0$/  horizon: 2.0/' "$work/changed.yaml" | sha256sum | cut -d' ' -f1)
  [[ $here != "$there" ]] || fail "the stand-in changes nothing"
  grep -qF "pre-flight: host h3 ($subnet.3): the scenario arrived changed (SHA-256 $there there, $here here)" "$work/changed.log" ||
    fail "no scenario-hash refusal naming h3 and both hashes: $(grep consensus-launch "$work/changed.log")"
  grep -qF "nothing was started (1 of 2 host(s) refused)" "$work/changed.log" || fail "not 1 of 2 hosts refused"
  [[ ! -e $work/changed ]] || fail "a refused run left a run folder"
  echo "  changed scenario refused: $(grep -o 'host h3 .*: the scenario arrived changed' "$work/changed.log")"
  settle

  # 2. Too little room on h3: its temporary folder is a 512 kB tmpfs; the run's share of h3
  # is the size bound of the CSVs of its two robots (plus its part of the run's own files).
  df_there=$(ip netns exec "$prefix-h1" ssh -F "$work/ssh/config" -o BatchMode=yes h3 'df -B1 --output=avail "$TMPDIR" | tail -n 1')
  ((df_there > 0 && df_there <= 524288)) || fail "h3's temporary folder is not the tiny tmpfs ($df_there bytes free)"
  shorten "$scenarios/paper-case2-T1.yaml" "$work/big-plain.yaml" 40.0 "[1, 2, 40]"
  place "$work/big-plain.yaml" "$work/big.yaml" h1 h2 h3
  one_command disk "$work/big.yaml"
  finish disk 1
  grep -qE "pre-flight: host h3 \($subnet\.3\): 0\.[0-9] MB free in $work/tmp-h3, its share of the run needs [0-9.]+ MB" "$work/disk.log" ||
    fail "no free-disk refusal naming h3: $(grep consensus-launch "$work/disk.log")"
  grep -q "pre-flight: host h2" "$work/disk.log" && fail "h2 (plenty of room) was refused too"
  [[ ! -e $work/disk ]] || fail "a refused run left a run folder"
  echo "  too little disk refused: $(grep -o 'host h3 .*MB free.*' "$work/disk.log")"
  # The control: the short scenario fits in h3's 512 kB and runs.
  one_command fits "$work/s.yaml"
  finish fits 0
  reference "$scenario_plain" "$work/plain.ref"
  same_csvs "$work/plain.ref" "$work/fits" "the short run, which fits on h3's tmpfs"
  settle
  ;;
esac

echo "PASS: test_distributed_ssh_cases $mode ($(elapsed "$started") s)"
