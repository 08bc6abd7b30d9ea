#!/bin/bash
# Secure runs (docs/security.md):
# 1. the paper's three scenarios (the short copies of test_distributed_paper.sh, and case 2
#    T = 1 s at full length through the scenario's `security: {enabled: true}`) run with DDS
#    Security and a CA made by the launcher are byte-identical to consensus-sim: every sample
#    arrived (one lost in the security handshake would stall the lockstep run), and no key is
#    left in the run folder or in the private folder afterwards;
# 2. against a secure run made with `consensus-security init`: an unauthenticated participant,
#    one with a certificate from another CA, and robot 3's own identity can neither read
#    (zero samples received) nor write (no reader matched) robot 5's samples to robot 6 (its
#    edge 5 -> 6: robot 3's identity may not even create that topic); robot 3 receives from
#    robot 5 over 5 -> 3, which its identity may read (and does receive on) but not write:
#    permissions are per edge; robot 3's identity can neither write a Hello
#    nor a Progress claiming robot 5 (access control refuses a writer in robot 5's partition:
#    no reader matched); the run completes, byte-identical to consensus-sim. The same reading
#    probe against a plain run does receive samples, and the same claim against a plain run
#    fails it, naming the second participant speaking for robot 5;
# 3. fail closed: a missing key, a key readable by others, permissions signed by another CA
#    and a folder made for another graph stop the run instead of running it unsecured;
# 4. nothing secret in ps or in world-readable files: while a secure run goes on, no command
#    line and no environment of its processes and no world-readable file of its run folder
#    holds key material (the PEM "PRIVATE KEY" text, a line of a key file, a key's DER bytes
#    or its private scalar); the scan finds each of those in a file that does hold them.
# Usage: test_distributed_secure.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR INTRUDER SECURITY
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
intruder=$6
security=$7
started=$(now_ms)

# no_secret_in DIR: no private key or certificate in a run folder.
no_secret_in() {
  if grep -rlE "PRIVATE KEY|BEGIN CERTIFICATE" "$1" >/dev/null 2>&1; then
    fail "$1 holds key material: $(grep -rlE 'PRIVATE KEY|BEGIN CERTIFICATE' "$1")"
  fi
}

# 1. Paper scenarios, secure, a new CA per run.
# Where the launcher keeps a run's material (and the user's port locks, which stay).
export XDG_RUNTIME_DIR=$work/runtime
mkdir -m 700 "$XDG_RUNTIME_DIR"
shorten "$scenarios/paper-case1.yaml" "$work/case1-short.yaml" 2.0 "[1, 2]"
shorten "$scenarios/paper-case2-T0.02.yaml" "$work/case2-T0.02-short.yaml" 2.0 "[1, 2]"
shorten "$scenarios/paper-case2-T1.yaml" "$work/case2-T1-short.yaml" 4.0 "[1, 2, 4]"
for name in case1-short case2-T0.02-short case2-T1-short; do
  t0=$(now_ms)
  reference "$work/$name.yaml" "$work/$name.ref"
  distributed "$work/$name.yaml" "$work/$name" --secure
  grep -q "clock + 6 robot process(es), secure" "$work/$name.log" ||
    fail "$name: not a secure run: $(head -n 3 "$work/$name.log")"
  same_csvs "$work/$name.ref" "$work/$name" "$name secure ($(elapsed "$t0") s)"
  no_secret_in "$work/$name"
  # Secure runs keep Cyclone's 100 ms heartbeat: with 500 ms the key exchange's repairs made
  # secure start-up three times longer.
  grep -q '<HeartbeatInterval>100ms</HeartbeatInterval>' "$work/$name/dds-robot-1.xml" ||
    fail "$name: dds-robot-1.xml of a secure run lacks the 100 ms heartbeat interval"
done
{ cat "$scenarios/paper-case2-T1.yaml"; printf '\nsecurity:\n  enabled: true\n'; } >"$work/case2-T1-secure.yaml"
t0=$(now_ms)
reference "$scenarios/paper-case2-T1.yaml" "$work/case2-T1.ref"
distributed "$work/case2-T1-secure.yaml" "$work/case2-T1"
grep -q ", secure," "$work/case2-T1.log" || fail "security.enabled did not make a secure run"
same_csvs "$work/case2-T1.ref" "$work/case2-T1" "paper-case2-T1 full length, security.enabled ($(elapsed "$t0") s)"
no_secret_in "$work/case2-T1"
# The run folder and its files follow the user's umask (077: the owner's alone).
(
  umask 077
  distributed "$work/case1-short.yaml" "$work/private" --secure
)
same_csvs "$work/case1-short.ref" "$work/private" "case1-short secure under umask 077"
shared=$(find "$work/private" -perm /077 | head -n 3)
[[ -z $shared ]] || fail "umask 077 not honoured: $(stat -c '%a %n' $shared)"
(
  umask 002
  distributed "$work/case1-short.yaml" "$work/group" --secure
)
[[ $(stat -c %a "$work/group/robot_1.csv") == 664 && $(stat -c %a "$work/group") == 775 ]] ||
  fail "umask 002 not honoured: $(stat -c '%a %n' "$work/group" "$work/group/robot_1.csv")"
echo "  the run folder follows the umask (077: 700/600, 002: 775/664)"
leftover=$(find "$XDG_RUNTIME_DIR" -mindepth 1 -not -path "$XDG_RUNTIME_DIR/consensus-dds-ports*" | head -n 3)
[[ -z $leftover ]] || fail "the launcher left security material behind: $leftover"
echo "  the run's CA and keys were made in \$XDG_RUNTIME_DIR and removed after the run"
# A launcher killed by SIGKILL cannot remove its run's keys: the next secure launch does, and says so.
"$launch" "$work/case1-short.yaml" --out "$work/killed" --secure >"$work/killed.log" 2>&1 &
killed=$!
for ((i = 0; i < 1500; i++)); do
  compgen -G "$XDG_RUNTIME_DIR/consensus-security.*/owner.pid" >/dev/null && break
  sleep 0.01
done
kill -KILL "$killed" 2>/dev/null || true
wait "$killed" 2>/dev/null || true
orphan=$(compgen -G "$XDG_RUNTIME_DIR/consensus-security.*" | head -n 1 || true)
[[ -n $orphan ]] || fail "no security material of the killed launch to clean up"
for ((i = 0; i < 500; i++)); do  # its children notice the launcher is gone and exit
  pgrep -f -- "--out $work/killed" >/dev/null || break
  sleep 0.02
done
distributed "$work/case1-short.yaml" "$work/after-kill" --secure
grep -q "removed the security material of a killed launch: $orphan (launcher pid $killed is gone)" \
  "$work/after-kill.log" || fail "the next launch did not name the killed launch's material: $(head -n 5 "$work/after-kill.log")"
leftover=$(find "$XDG_RUNTIME_DIR" -mindepth 1 -not -path "$XDG_RUNTIME_DIR/consensus-dds-ports*" | head -n 3)
[[ -z $leftover ]] || fail "security material left behind after a killed launch: $leftover"
echo "  a SIGKILLed launcher's keys are removed by the next secure launch, which names them"

# 2. Intruders against a secure run with a lab's folder.
shorten "$scenarios/paper-case2-T1.yaml" "$work/long.yaml" 800.0 "[1, 2, 800]"
"$security" init "$work/long.yaml" --out "$work/lab" >/dev/null
"$security" init "$work/long.yaml" --out "$work/other-ca" >/dev/null
[[ $(stat -c %a "$work/lab") == 700 ]] || fail "the security folder is not private"
for key in "$work"/lab/*.key*; do
  [[ $(stat -c %a "$key") == 600 ]] || fail "$key has mode $(stat -c %a "$key"), not 600"
done
reference "$work/long.yaml" "$work/long.ref"

# probe_run OUT LAUNCHER-OPTIONS... -- PROBE... [--then PROBE...]: starts a run, waits until its
# robots are ready, runs the probes "NAME ATTACK FROM TO [--security DIR --as WHO]" (robot FROM's
# samples on its edge FROM -> TO) in parallel
# for 3 s, then those after --then, and waits for the run. Output: $work/OUT.NAME. Readers and
# writers run in separate groups: intruders of one kind would otherwise match each other.
probe_run() {
  local out=$1 i cmdline config domain
  shift
  local options=()
  while [[ $1 != -- ]]; do options+=("$1"); shift; done
  shift
  timeout --kill-after=5 120 "$launch" "$work/long.yaml" --out "$work/$out" "${options[@]}" \
    >"$work/$out.log" 2>&1 &
  local launcher=$!
  for ((i = 0; i < 1000; i++)); do
    cmdline=$(pgrep -af -- "consensus-clock .*--dds-config $work/$out" | head -n 1 || true)
    [[ -n $cmdline ]] && break
    kill -0 "$launcher" 2>/dev/null || fail "$out: the launcher ended early: $(tail "$work/$out.log")"
    sleep 0.01
  done
  [[ -n $cmdline ]] || fail "$out: no clock process"
  # The run's dds.xml next to the clock's own config: what any tool joining the run uses
  # (ephemeral ports, the run's processes as peers).
  config=$(dirname "$(grep -oE -- '--dds-config [^ ]+' <<<"$cmdline" | cut -d' ' -f2)")/dds.xml
  domain=$(grep -oE -- '--domain [0-9]+' <<<"$cmdline" | cut -d' ' -f2)
  cp "$config" "$work/$out.dds.xml"
  wait_until_ready "$work/$out.log" "$launcher" || true
  local probes=() p
  while (($#)); do
    if [[ $1 == --then ]]; then
      shift
      for p in "${probes[@]}"; do wait "$p" || fail "$out: a probe failed: $(tail -n 3 "$work/$out".*)"; done
      probes=()
      continue
    fi
    local name=$1 attack=$2 robot=$3 to=$4
    shift 4
    local identity=()
    if [[ ${1:-} == --security ]]; then identity=("$1" "$2" "$3" "$4"); shift 4; fi
    timeout 40 "$intruder" --dds-config "$work/$out.dds.xml" --domain "$domain" --attack "$attack" \
      --robot "$robot" --to "$to" --linger 3 "${identity[@]}" >"$work/$out.$name" 2>&1 &
    probes+=($!)
  done
  for p in "${probes[@]}"; do wait "$p" || fail "$out: a probe failed: $(tail -n 3 "$work/$out".*)"; done
  local status=0
  wait "$launcher" || status=$?
  if [[ -n ${probe_run_expecting_failure:-} ]]; then
    ((status != 0 && status < 124)) || fail "$out: the run did not fail (exit $status)"
    return 0
  fi
  ((status == 0)) || fail "$out: the run failed ($status): $(tail -n 15 "$work/$out.log")"
}

# result OUT NAME: the probe's final counts "received R samples, wrote W, matched M".
result() {
  grep -oE "received [0-9]+ samples, wrote [0-9]+, matched [0-9]+" "$work/$1.$2" ||
    fail "$1 $2: the probe printed no result: $(cat "$work/$1.$2")"
}

t0=$(now_ms)
probe_run plain -- read secure-read 5 6
r=$(result plain read)
[[ $r =~ ^received\ ([0-9]+) ]] && ((BASH_REMATCH[1] > 0)) ||
  fail "the probe reads nothing even from a plain run ($r): it could not see a refusal"
echo "  control, plain run: the reading probe got: $r"

probe_run secure --security-dir "$work/lab" -- \
  unauth-read secure-read 5 6 \
  other-ca-read secure-read 5 6 --security "$work/other-ca" --as robot_3 \
  robot3-read secure-read 5 6 --security "$work/lab" --as robot_3 \
  robot3-own-edge secure-read 5 3 --security "$work/lab" --as robot_3 \
  --then \
  unauth-write secure-write 5 6 \
  other-ca-write secure-write 5 6 --security "$work/other-ca" --as robot_3 \
  robot3-write secure-write 5 3 --security "$work/lab" --as robot_3 \
  robot3-write-other secure-write 5 6 --security "$work/lab" --as robot_3 \
  robot3-claim secure-claim 5 6 --security "$work/lab" --as robot_3
for name in unauth-read unauth-write other-ca-read other-ca-write robot3-read robot3-write \
  robot3-write-other robot3-claim; do
  r=$(result secure $name)
  [[ $r =~ ^received\ 0\ samples,\ wrote\ [0-9]+,\ matched\ 0$ ]] ||
    fail "secure run, $name: $r: $(cat "$work/secure.$name")"
  echo "  secure run, $name: $r$(grep -m 1 -o 'refused: [^:]*' "$work/secure.$name" | sed 's/^/; /')"
done
# Robot 3 may read its in-edge 5 -> 3 (so the topic is created), but not write it.
grep -q "refused: a writer of robot 5's samples (edge 5 -> 3): .*Not Allowed By Security" "$work/secure.robot3-write" ||
  fail "robot 3 was allowed to create a writer of robot 5's samples: $(cat "$work/secure.robot3-write")"
# Edge 5 -> 6 is none of robot 3's: access control refuses it the topic itself.
for name in robot3-read robot3-write-other; do
  grep -q "refused: the sample topic of edge 5 -> 6: .*Not Allowed By Security" "$work/secure.$name" ||
    fail "robot 3 was allowed the topic of edge 5 -> 6 ($name): $(cat "$work/secure.$name")"
done
# The control: robot 3's identity may read its own in-edge 5 -> 3, and does receive there.
grep -q "created a reader of robot 5's samples (edge 5 -> 3)" "$work/secure.robot3-own-edge" ||
  fail "robot 3 may not read its own in-edge 5 -> 3: $(cat "$work/secure.robot3-own-edge")"
r=$(result secure robot3-own-edge)
[[ $r =~ ^received\ ([0-9]+) ]] && ((BASH_REMATCH[1] > 0)) ||
  fail "robot 3's identity received nothing on its own in-edge 5 -> 3 ($r)"
echo "  secure run, robot3-own-edge (control: its in-edge 5 -> 3): $r"
for what in Hello Progress; do
  grep -q "refused: a $what writer in robot 5's partition: .*Not Allowed By Security" "$work/secure.robot3-claim" ||
    fail "robot 3 was allowed a $what writer in robot 5's partition: $(cat "$work/secure.robot3-claim")"
done
same_csvs "$work/long.ref" "$work/secure" "secure run under attack ($(elapsed "$t0") s)"

# The same claim against a plain run: the clock matches it and fails the run, naming it (so
# the secure check above could fail).
t0=$(now_ms)
probe_run_expecting_failure=1 probe_run plain-claim -- claim secure-claim 5 6
grep -q "another process is publishing as robot 5" "$work/plain-claim.log" ||
  fail "plain run: a claim of robot 5 was not named: $(tail -n 8 "$work/plain-claim.log")"
r=$(result plain-claim claim)
[[ $r =~ matched\ ([1-9][0-9]*)$ ]] || fail "plain run: the claim matched no reader ($r)"
echo "  control, plain run: the claim ($r) failed the run: $(grep -m 1 -o 'another process is publishing as robot 5: .\{0,60\}' "$work/plain-claim.log") ($(elapsed "$t0") s)"

# 3. Fail closed.
refused() {
  local name=$1 expected=$2 dir=$3 status=0
  timeout --kill-after=5 60 "$launch" "$work/case1-short.yaml" --out "$work/$name" \
    --security-dir "$dir" >"$work/$name.log" 2>&1 || status=$?
  ((status != 0 && status < 124)) || fail "$name: the run did not fail closed (exit $status)"
  grep -q "$expected" "$work/$name.log" ||
    fail "$name: no '$expected' in: $(tail -n 8 "$work/$name.log")"
  grep -q "run complete" "$work/$name.log" && fail "$name: a robot ran"
  echo "  refused, $name: $(grep -m 1 -o "$expected.\{0,60\}" "$work/$name.log")"
}
"$security" init "$work/case1-short.yaml" --out "$work/c1lab" >/dev/null
"$security" init "$work/case1-short.yaml" --out "$work/c1other" >/dev/null
cp -a "$work/c1lab" "$work/nokey" && rm "$work/nokey/robot_2.key.pem"
refused missing-key "has no private key of robot_2" "$work/nokey"
cp -a "$work/c1lab" "$work/openkey" && chmod 644 "$work/openkey/robot_4.key.pem"
refused readable-key "readable by others" "$work/openkey"
cp -a "$work/c1lab" "$work/forged" && cp "$work/c1other/robot_3.permissions.p7s" "$work/forged/"
refused foreign-permissions "secure dds_create_participant" "$work/forged"
refused other-graph "were made for another graph" "$work/lab"  # case 2's folder, case 1's run

# 4. Secrets. key_patterns DIR OUT: what would betray a key of DIR: OUT.text holds the PEM
# marker and every base64 line of every private key, OUT.hex each key's DER bytes and its
# private scalar in hex (for binary data such as an environment).
key_patterns() {
  local key der
  {
    echo "PRIVATE KEY"
    grep -hv -- "-----" "$1"/*.key* | awk 'length >= 16'
  } >"$2.text"
  for key in "$1"/*.key*; do
    der=$(grep -v -- "-----" "$key" | base64 -d | od -An -tx1 -v | tr -d ' \n')
    echo "$der"
    # PKCS#8 EC key: ... 02 01 01 04 20 <32-byte private scalar> ...
    [[ $der =~ 0201010420([0-9a-f]{64}) ]] && echo "${BASH_REMATCH[1]}"
  done >"$2.hex"
  [[ $(wc -l <"$2.hex") -ge 2 ]] || fail "no private key in $1 to scan for"
}
# holds_secret FILE PATTERNS: FILE (text or binary) holds some of the key material.
holds_secret() {
  grep -aqF -f "$2.text" "$1" 2>/dev/null && return 0
  od -An -tx1 -v "$1" 2>/dev/null | tr -d ' \n' | grep -qF -f "$2.hex"
}
shorten "$scenarios/paper-case2-T1.yaml" "$work/scan.yaml" 200.0 "[1, 2, 200]"
timeout --kill-after=5 120 "$launch" "$work/scan.yaml" --out "$work/scan" --secure \
  >"$work/scan.log" 2>&1 &
scan_launcher=$!
wait_until_ready "$work/scan.log" "$scan_launcher" ||
  fail "the secure run to scan ended early: $(tail "$work/scan.log")"
# Copied at once, while every process runs (the keys are removed with the run), scanned after.
material=$(compgen -G "$XDG_RUNTIME_DIR/consensus-security.*" | head -n 1 || true)
[[ -n $material ]] || fail "no security material of the running secure run"
[[ -d $material/run ]] && material=$material/run
mkdir -m 700 "$work/keys"
cp "$material"/*.key* "$work/keys/" || fail "could not copy the keys of the running secure run"
pids=("$scan_launcher" $(pgrep -f -- "--out $work/scan" || true))
scanned=0
for pid in "${pids[@]}"; do
  for what in cmdline environ; do
    cp "/proc/$pid/$what" "$work/proc.$pid.$what" 2>/dev/null && scanned=$((scanned + 1))
  done
done
((${#pids[@]} >= 8)) || fail "expected the launcher, the clock and 6 robots, found pids ${pids[*]}"
key_patterns "$work/keys" "$work/patterns"
# The scan can fail: it finds the key file itself, its DER bytes, its scalar alone and one of
# its lines in an environment.
some_key=$work/keys/robot_3.key.pem
holds_secret "$some_key" "$work/patterns" || fail "the scan misses the key file itself"
grep -v -- "-----" "$some_key" | base64 -d >"$work/key.der"
holds_secret "$work/key.der" "$work/patterns" || fail "the scan misses a key's DER bytes"
[[ $(od -An -tx1 -v "$work/key.der" | tr -d ' \n') =~ 0201010420([0-9a-f]{64}) ]] ||
  fail "no private scalar in $some_key"
printf '%b' "$(sed 's/../\\x&/g' <<<"${BASH_REMATCH[1]}")" >"$work/key.scalar"
holds_secret "$work/key.scalar" "$work/patterns" || fail "the scan misses a key's private scalar"
printf 'X=%s\0' "$(sed -n 2p "$some_key")" >"$work/fake-environ"
holds_secret "$work/fake-environ" "$work/patterns" || fail "the scan misses a key line in an environment"
for copy in "$work"/proc.*; do
  pid=${copy#"$work/proc."}
  holds_secret "$copy" "$work/patterns" &&
    fail "the ${pid#*.} of pid ${pid%%.*} ($(tr '\0' ' ' <"$work/proc.${pid%%.*}.cmdline" | cut -c1-80)) holds key material"
done
((scanned >= 16)) || fail "scanned only $scanned command lines and environments"
readable=0
while IFS= read -r -d '' file; do
  holds_secret "$file" "$work/patterns" && fail "$file is world-readable and holds key material"
  readable=$((readable + 1))
done < <(find "$work"/scan* -maxdepth 2 -type f -perm -o+r -print0 2>/dev/null)
wait "$scan_launcher" || fail "the scanned secure run failed: $(tail -n 8 "$work/scan.log")"
echo "  no key material in $scanned command lines and environments of ${#pids[@]} processes, nor in $readable world-readable files of the run folder"

echo "PASS: test_distributed_secure ($(elapsed "$started") s)"
