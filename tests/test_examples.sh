#!/bin/bash
# Every scenario shipped in launch/scenarios/ (found by glob: a new file without checks here
# fails this test), run as its header says and checked for what its header claims (and one of
# tools/make-scenario, for the schema check):
#   - it loads and passes consensus-check, uses only keys of the scenario schema
#     (consensus-sim --schema, i.e. docs/scenario.md), and every doc its comments cite exists;
#     an example is listed in the README's table with one of its commands;
#   - an example's header has the lines "# Example:", "# What it shows:", "# What to look at:"
#     and its commands as "# $ COMMAND" lines, which are run verbatim from a copy of the
#     repository's layout (build/bin, launch/scenarios, runs/), horizons shortened where the
#     run needs processes or the wall clock;
#   - what the feature claims, from the run's own files: sampled control converges near the
#     continuous run; MuJoCo gives the analytic arm's result in other bits; the link refuses
#     nothing and its encoders quantise; real time runs every cycle and its recorded network
#     replays in consensus-sim byte for byte; the secure run is secure and gives consensus-sim's
#     bits; two hosts (network namespaces, root only, else that file's run is skipped and said)
#     give consensus-sim's bits; the live view serves the run's channels to a WebSocket client
#     and run.mcap is complete; each network model loses and delays what it says.
# Usage: test_examples.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
source "$(dirname "${BASH_SOURCE[0]}")/namespace_hosts.sh"
check=$(dirname "$sim")/consensus-check
started=$(now_ms)

# The repository's layout, so that the headers' commands run as written.
root=$work/root
mkdir -p "$root/build" "$root/launch" "$root/runs"
ln -s "$(dirname "$sim")" "$root/build/bin"
cp -r "$scenarios" "$root/launch/scenarios"
"$sim" --schema >"$work/schema.md"

# ours PROGRAM: pids of PROGRAM processes started in $root (the headers' commands use relative
# paths, so the work folder is not on their command lines); the cleanup kills those left over.
ours() {
  local pid
  for pid in $(pgrep -x "${1:0:15}" || true); do
    [[ $(readlink "/proc/$pid/cwd" 2>/dev/null) == "$root"* ]] && echo "$pid"
  done
  return 0
}
kill_ours() {
  local program pid
  for program in consensus-launch consensus-clock consensus-agent consensus-robot; do
    for pid in $(ours $program); do kill -9 "$pid" 2>/dev/null || true; done
  done
}
extra_cleanup=kill_ours

# json_check DIR PYTHON: runs PYTHON with `s` = DIR/summary.json, `d` = DIR; fails on an assert.
json_check() {
  python3 - "$1" "$2" <<'PY' || fail "$(basename "$1"): the checks above failed"
import json, sys
d, code = sys.argv[1], sys.argv[2]
s = json.load(open(d + "/summary.json"))
exec(code)
PY
}

# shorten_copy NAME HORIZON CHECKPOINTS: the copy of NAME.yaml in $root runs HORIZON s.
shorten_copy() {
  local file=$root/launch/scenarios/$1.yaml
  sed -i -E -e "s/^(  horizon: )[0-9.]+/\1$2/" -e "s/^(  checkpoints: )\[[^]]*\]/\1$3/" "$file"
  grep -qE "^  horizon: $2( |\$)" "$file" || fail "could not shorten $1.yaml"
}

# run_commands NAME [PREFIX...]: runs each "# $ " line of NAME.yaml from $root (in order, each
# bounded by `timeout`), logging to $work/NAME.log; fails if one fails.
run_commands() {
  local name=$1 file=$root/launch/scenarios/$1.yaml cmd status
  shift
  local count=0
  while IFS= read -r cmd; do
    count=$((count + 1))
    echo "  $name: \$ $cmd"
    status=0
    (cd "$root" && timeout --kill-after=5 120 "$@" bash -c "$cmd") >>"$work/$name.log" 2>&1 || status=$?
    ((status == 0)) || fail "$name: '$cmd' exited with $status: $(tail -n 15 "$work/$name.log")"
  done < <(sed -n 's/^# \$ //p' "$file")
  ((count > 0)) || fail "$name.yaml has no '# \$ COMMAND' line"
}

# same_as_sim NAME: consensus-sim of the (shortened) copy gives the CSVs of runs/NAME.
same_as_sim() {
  reference "$root/launch/scenarios/$1.yaml" "$work/$1.ref"
  same_csvs "$work/$1.ref" "$root/runs/$1" "$1"
}

# The generic checks of one file: loads, passes the pre-flight check, schema keys only, header.
generic_checks() {
  local file=$1 kind=${2:-shipped} name status=0
  name=$(basename "$file" .yaml)
  "$check" "$file" >"$work/$name.check" 2>&1 || status=$?
  ((status == 0)) || fail "$name.yaml: consensus-check exited with $status: $(tail -n 5 "$work/$name.check")"
  python3 - "$file" "$work/schema.md" "$src" "$kind" <<'PY' || fail "$name.yaml: see above"
import os, re, sys, yaml
path, schema_md, src, kind = sys.argv[1:]
name = os.path.basename(path)[:-5]
text = open(path).read()
# The schema's tables: "### `section`" then "| `key` | ..." rows.
schema, section = {}, None
for line in open(schema_md):
    m = re.match(r"### `(.+)`", line)
    if m:
        section = m.group(1)
        schema[section] = set()
    m = re.match(r"\| `([^`]+)` \|", line)
    if m and section:
        schema[section].add(m.group(1))
# Where each mapping of a scenario is described.
def walk(node, section, where):
    assert isinstance(node, dict), f"{where}: expected a mapping"
    for key, value in node.items():
        assert key in schema[section], f"{name}.yaml: {where}{key}: not a key of `{section}` in the schema"
        sub = {("(top level)", "robots"): "robots[]", ("(top level)", "hosts"): "hosts[]",
               ("robots[]", "links"): "links[]", ("graph", "edges"): "edges[]",
               ("(top level)", "hardware"): "hardware", ("robots[]", "hardware"): "hardware",
               ("robots[]", "controller"): "controller", ("graph", "network"): "network",
               ("edges[]", "network"): "network"}.get((section, key))
        if sub is None and f"{section}.{key}" in schema:
            sub = f"{section}.{key}"
        if sub is None and section == "(top level)" and key in schema:
            sub = key
        if sub is None or value is None:
            continue
        items = value if isinstance(value, list) else [value]
        for i, item in enumerate(items):
            if isinstance(item, dict):  # "1 -> 2" edges are strings
                walk(item, sub, f"{where}{key}{'[%d]' % i if isinstance(value, list) else ''}.")
walk(yaml.safe_load(text), "(top level)", "")
for doc in sorted(set(re.findall(r"docs/[A-Za-z0-9_.-]+\.md", text))):
    assert os.path.isfile(os.path.join(src, doc)), f"{name}.yaml cites {doc}, which does not exist"
if kind == "shipped" and not name.startswith("paper-"):
    header = [l for l in text.splitlines() if l.startswith("#")]
    for part in ("# Example:", "# What it shows:", "# What to look at:"):
        assert any(l.startswith(part) for l in header), f"{name}.yaml: no '{part}' line in its header"
    commands = [l[4:] for l in header if l.startswith("# $ ")]
    assert commands, f"{name}.yaml: no '# $ COMMAND' line"
    for c in commands:
        assert f"launch/scenarios/{name}.yaml" in c, f"{name}.yaml: '{c}' does not run this file"
    # The README's table of examples lists it with one of its commands.
    rows = [l for l in open(os.path.join(src, "README.md")) if l.startswith(f"| `{name}.yaml` |")]
    assert len(rows) == 1, f"README.md has {len(rows)} rows for {name}.yaml in its table of examples"
    assert any(f"`{c}`" in rows[0] for c in commands), f"README.md's row of {name}.yaml shows none of its commands"
print(f"  {name}.yaml: loads, passes consensus-check, schema keys only, cited docs exist")
PY
}

files=("$scenarios"/*.yaml)
((${#files[@]} >= 11)) || fail "only ${#files[@]} scenarios in $scenarios"
for file in "${files[@]}"; do generic_checks "$file"; done
# tools/make-scenario writes scenarios too: only keys of the schema.
python3 "$src/tools/make-scenario" --robots 5 --seed 3 --out "$work/generated.yaml"
generic_checks "$work/generated.yaml" generated

for file in "${files[@]}"; do
  name=$(basename "$file" .yaml)
  t0=$(now_ms)
  case $name in
  paper-*)
    # The paper's runs at full length are distributed_paper's; here a short one of each.
    shorten_copy "$name" 2.0 "[1, 2]"
    reference "$root/launch/scenarios/$name.yaml" "$work/$name.ref"
    json_check "$work/$name.ref" 'assert s["status"] == "completed" and s["final_time"] == 2.0, s["status"]'
    ;;
  sampled-500hz)
    run_commands "$name"
    # The continuous design it samples: paper-case2-T0.02 over the same 10 s.
    cp "$scenarios/paper-case2-T0.02.yaml" "$work/continuous.yaml"
    sed -i -E -e 's/^(  horizon: )[0-9.]+/\110.0/' -e 's/^(  checkpoints: ).*/\1[1, 2, 5, 10]/' "$work/continuous.yaml"
    reference "$work/continuous.yaml" "$work/continuous"
    json_check "$root/runs/$name" '
import csv
c = json.load(open(d + "/../../../continuous/summary.json"))
assert s["status"] == "completed" and s["convergence_time"] is not None, (s["status"], s["convergence_time"])
gap = max(abs(a - b) for a, b in zip(s["consensus_point"], c["consensus_point"]))
assert 1e-5 < gap < 1e-2, f"consensus point {gap} rad from the continuous one"
t = [float(r["t"]) for r in csv.DictReader(open(d + "/robot_1.csv"))]
assert all(abs(b - a - 0.02) < 1e-9 for a, b in zip(t, t[1:])), "rows are not 10 periods of 2 ms apart"
print("  sampled at 500 Hz: converged at %.2f s (continuous %.2f s), consensus point %.1e rad from the continuous one"
      % (s["convergence_time"], c["convergence_time"], gap))'
    ;;
  mujoco-plant)
    run_commands "$name"
    sed 's/^  backend: mujoco /  backend: analytic/' "$root/launch/scenarios/$name.yaml" >"$work/analytic.yaml"
    grep -q "^  backend: analytic" "$work/analytic.yaml" || fail "could not make the analytic twin"
    reference "$work/analytic.yaml" "$work/analytic"
    differs=0
    for f in "$work"/analytic/robot_*.csv; do cmp -s "$f" "$root/runs/$name/${f##*/}" || differs=1; done
    ((differs)) || fail "$name: MuJoCo gave the analytic arm's bits: was MuJoCo run at all?"
    json_check "$root/runs/$name" '
a = json.load(open(d + "/../../../analytic/summary.json"))
assert s["status"] == "completed" and s["convergence_time"] is not None, s["status"]
gap = max(abs(x - y) for x, y in zip(s["consensus_point"], a["consensus_point"]))
assert gap < 1e-12, f"MuJoCo and the analytic arm end {gap} rad apart"
print("  MuJoCo: converged at %.2f s, %.1e rad from the analytic arm, other bits" % (s["convergence_time"], gap))'
    ;;
  hardware-link)
    shorten_copy "$name" 2.0 "[1, 2]"
    run_commands "$name"
    grep -q "clock + 6 robot process(es)" "$work/$name.log" || fail "$name: not run as clock + 6 agent processes"
    loopback_only "$root/runs/$name/dds.xml"
    json_check "$root/runs/$name" '
import csv, glob
assert s["status"] == "completed" and s["link_warnings"] == [], (s["status"], s["link_warnings"])
clamps = 0
for r in s["robots"]:
    side = r["robot_side"]
    assert side["accepted"] == 2000 and side["rejected"] == 0 and side["refused"] == [], side
    assert side["fault"] == "none" and side["watchdog_trips"] == 0, side
    clamps += side["clamps"]
assert clamps > 0, "no torque was clamped to torque_limit"
res = 1.2e-5
for f in glob.glob(d + "/robot_*.csv"):
    for row in csv.DictReader(open(f)):
        for j in ("q1", "q2"):
            n = float(row[j]) / res
            assert abs(n - round(n)) < 1e-6, f"{f}: {j} = {row[j]} is not a multiple of {res}"
print("  link: 6 x 2000 commands accepted, nothing refused, %d torques clamped, every q a multiple of 1.2e-5 rad" % clamps)'
    ;;
  realtime)
    shorten_copy "$name" 2.0 "[1, 2]"
    run_commands "$name"
    grep -q "clock + 6 robot process(es), real time" "$work/$name.log" ||
      fail "$name: not a real-time run: $(head -n 3 "$work/$name.log")"
    json_check "$root/runs/$name" '
rt = s["realtime"]
assert s["status"] == "completed" and rt["cycles"] == 6 * 2001, (s["status"], rt["cycles"])
print("  real time: %d cycles, %d deadline misses, %d late samples" % (rt["cycles"], rt["deadline_misses"], rt["late_samples"]))'
    [[ -f $root/runs/$name/network.csv ]] || fail "$name: no network.csv"
    # The header's replay: a copy next to the run folder with graph.network.trace.
    sed 's/^graph: .*/&\n  network: {trace: realtime}/' "$root/launch/scenarios/$name.yaml" >"$root/runs/replay.yaml"
    grep -q "^  network: {trace: realtime}" "$root/runs/replay.yaml" || fail "could not write the replay"
    reference "$root/runs/replay.yaml" "$work/replay"
    same_csvs "$work/replay" "$root/runs/$name" "$name replayed by consensus-sim"
    ;;
  secure)
    shorten_copy "$name" 2.0 "[1, 2]"
    export XDG_RUNTIME_DIR=$work/runtime # where the launcher keeps the run's CA and keys
    mkdir -m 700 "$XDG_RUNTIME_DIR"
    run_commands "$name" &
    runner=$!
    # While it runs: the run's CA made robot 6 a certificate, and robot 6's agent was given the
    # security folder (a path: no secret on a command line).
    material="" given=""
    while kill -0 "$runner" 2>/dev/null; do
      compgen -G "$XDG_RUNTIME_DIR/consensus-security.*/*/robot_6.cert.pem" >/dev/null && material=1
      for pid in $(ours consensus-agent); do
        tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null | grep -qE -- "--id 6 .*--security $XDG_RUNTIME_DIR/consensus-security" && given=1
      done
      sleep 0.01
    done
    wait "$runner" || exit 1
    [[ -n $material ]] || fail "$name: no certificate of robot 6 was made while it ran"
    [[ -n $given ]] || fail "$name: robot 6's agent was not given the security folder"
    grep -q "clock + 6 robot process(es), secure" "$work/$name.log" ||
      fail "$name: not a secure run: $(head -n 3 "$work/$name.log")"
    leftover=$(find "$XDG_RUNTIME_DIR" -mindepth 1 -not -path "$XDG_RUNTIME_DIR/consensus-dds-ports*" | head -n 3)
    [[ -z $leftover ]] || fail "$name: security material left behind: $leftover"
    if grep -rlE "PRIVATE KEY|BEGIN CERTIFICATE" "$root/runs/$name" >/dev/null; then
      fail "$name: the run folder holds key material"
    fi
    loopback_only "$root/runs/$name/dds.xml"
    same_as_sim "$name"
    unset XDG_RUNTIME_DIR
    echo "  secure: certificates made for the run and removed after it, none in the run folder"
    ;;
  two-hosts)
    shorten_copy "$name" 2.0 "[1, 2]"
    if ((EUID != 0)) || ! command -v ip >/dev/null || ! ip netns list >/dev/null 2>&1; then
      echo "  $name: SKIPPED its run: needs root and ip netns for the stand-in hosts (loaded and checked above)"
      continue
    fi
    # The header's recipe: two namespaces joined by a veth pair, with the scenario's addresses
    # (names unique to this run of the test).
    ns_a=cnsx$$-a ns_b=cnsx$$-b
    remove_namespaces() {
      kill_ours
      ip netns del "$ns_a" 2>/dev/null || true
      ip netns del "$ns_b" 2>/dev/null || true
    }
    extra_cleanup=remove_namespaces
    { ip netns add "$ns_a" && ip netns add "$ns_b"; } || fail "cannot create network namespaces"
    ip -n "$ns_a" link add eth0 type veth peer name eth0 netns "$ns_b"
    ip -n "$ns_a" addr add 10.213.7.1/24 dev eth0
    ip -n "$ns_b" addr add 10.213.7.2/24 dev eth0
    for ns in "$ns_a" "$ns_b"; do ip -n "$ns" link set eth0 up && ip -n "$ns" link set lo up; done
    mapfile -t commands < <(sed -n 's/^# \$ //p' "$root/launch/scenarios/$name.yaml")
    ((${#commands[@]} == 2)) || fail "$name: expected one command per host, got ${#commands[@]}"
    pids=()
    for k in 0 1; do
      ns=$([[ $k == 0 ]] && echo "$ns_a" || echo "$ns_b")
      echo "  $name (in namespace $ns): \$ ${commands[k]}"
      (cd "$root" && timeout --kill-after=5 90 ip netns exec "$ns" bash -c "${commands[k]}") >"$work/$name.$k.log" 2>&1 &
      pids+=($!)
    done
    for k in 0 1; do
      wait "${pids[k]}" || fail "$name: '${commands[k]}' failed: $(tail -n 15 "$work/$name.$k.log")"
    done
    grep -q "clock + 3 robot process(es) on lab-a" "$work/$name.0.log" || fail "lab-a did not run the clock + 3 robots"
    grep -q "3 robot process(es) on lab-b" "$work/$name.1.log" || fail "lab-b did not run 3 robots"
    json_check "$root/runs/$name" 'assert s["status"] == "completed", s["status"]'
    same_as_sim "$name"
    remove_namespaces
    ;;
  recording-live)
    # The client starts first and joins as soon as the launcher prints the address: the live
    # view serves only while the run goes (about 3 s here).
    python3 - "$work/$name.log" >"$work/$name.client" 2>&1 <<'PY' &
import base64, json, os, re, socket, sys, time
deadline = time.monotonic() + 60
url = None
while url is None:
    assert time.monotonic() < deadline, "no 'live view: ws://127.0.0.1:PORT' line within 60 s"
    try:
        m = re.search(r"^live view: (ws://127\.0\.0\.1:[0-9]+)", open(sys.argv[1]).read(), re.M)
        url = m and m.group(1)
    except FileNotFoundError:
        pass
    time.sleep(0.005)
host, port = url[len("ws://"):].split(":")
s = socket.create_connection((host, int(port)), timeout=10)
key = base64.b64encode(os.urandom(16)).decode()
s.sendall(("GET / HTTP/1.1\r\nHost: %s:%s\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
           "Sec-WebSocket-Key: %s\r\nSec-WebSocket-Version: 13\r\n"
           "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n" % (host, port, key)).encode())
buf = b""
while b"\r\n\r\n" not in buf:
    chunk = s.recv(4096)
    assert chunk, "connection closed during the handshake"
    buf += chunk
head, buf = buf.split(b"\r\n\r\n", 1)
assert head.startswith(b"HTTP/1.1 101"), head
def read(n):
    global buf
    while len(buf) < n:
        chunk = s.recv(65536)
        assert chunk, "connection closed"
        buf += chunk
    out, buf = buf[:n], buf[n:]
    return out
def message():  # (opcode, payload) of the next message, its fragments joined
    opcode, payload = None, b""
    while True:
        b0, b1 = read(2)
        n = b1 & 0x7F
        if n == 126:
            n = int.from_bytes(read(2), "big")
        elif n == 127:
            n = int.from_bytes(read(8), "big")
        opcode = opcode if b0 & 0x0F == 0 else b0 & 0x0F
        payload += read(n)
        if b0 & 0x80:  # FIN
            return opcode, payload
ops, topics = [], set()
while "advertise" not in ops:
    opcode, payload = message()
    if opcode == 1:  # text: one JSON message
        m = json.loads(payload)
        ops.append(m["op"])
        if m["op"] == "advertise":
            topics = {c["topic"] for c in m["channels"]}
assert ops[0] == "serverInfo", ops
for t in ["/consensus", "/log"] + ["/robot_%d/state" % i for i in range(1, 7)]:
    assert t in topics, (t, topics)
print("live view %s: %s; channels %s" % (url, ", ".join(ops), ", ".join(sorted(topics))))
PY
    client=$!
    run_commands "$name"
    wait "$client" || fail "$name: the live view did not serve the run: $(cat "$work/$name.client")"
    echo "  $(cat "$work/$name.client")"
    json_check "$root/runs/$name" '
mcap = open(d + "/run.mcap", "rb").read()
magic = b"\x89MCAP0\r\n"
assert mcap.startswith(magic) and mcap.endswith(magic), "run.mcap is not a complete MCAP file"
assert s["status"] == "completed" and s["convergence_time"] is not None, s["status"]
print("  run.mcap: %d bytes, complete; converged at %.2f s" % (len(mcap), s["convergence_time"]))'
    ;;
  network-models)
    run_commands "$name"
    json_check "$root/runs/$name" '
import csv
assert s["status"] == "completed" and s["convergence_time"] is not None, s["status"]
edges = {(e["from"], e["to"]): e for e in s["edges"]}
assert len(edges) == 9, edges.keys()
rows = list(csv.DictReader(open(d + "/network.csv")))
def bursts(f, t):  # lengths of the runs of consecutive lost samples on edge f -> t
    out, run = [], 0
    for r in rows:
        if (int(r["from"]), int(r["to"])) == (f, t):
            if r["lost"] == "1": run += 1
            elif run: out.append(run); run = 0
    return out + ([run] if run else [])
rate = lambda e: e["lost"] / e["samples"]
assert 0.17 < rate(edges[1, 2]) < 0.23, edges[1, 2]
b12, b23 = bursts(1, 2), bursts(2, 3)
assert 0.1 < rate(edges[2, 3]) < 0.25, edges[2, 3]
mean = lambda b: sum(b) / len(b)
assert mean(b12) < 1.6 and 3 < mean(b23) < 5.5, (mean(b12), mean(b23))  # 1/(1 - p) and 1/r
trace = [l.split(",")[1] for l in open(d + "/../../launch/scenarios/network-delay-trace.csv")
         if l[0].isdigit()]
assert edges[4, 5]["lost"] == trace[:edges[4, 5]["samples"]].count("lost\n") == 50, edges[4, 5]
assert edges[4, 5]["delay_max"] >= 0.02 + 0.04, edges[4, 5]
assert edges[5, 6]["delay_max"] >= 0.045, edges[5, 6]
assert edges[3, 4]["lost"] == 0 and 0.025 < edges[3, 4]["delay_mean"] and edges[3, 4]["delay_max"] <= 0.05 + 1e-9, edges[3, 4]
for key in ((6, 1), (3, 1), (5, 3), (2, 6)):
    e = edges[key]
    assert e["lost"] == 0 and 0.02 < e["delay_max"] <= 0.03 + 1e-9, e
print("  network: loss %.1f %% (bursts of %.2f) on 1 -> 2, %.1f %% (bursts of %.2f) on 2 -> 3, the trace'"'"'s 50 on 4 -> 5; converged at %.2f s"
      % (100 * rate(edges[1, 2]), mean(b12), 100 * rate(edges[2, 3]), mean(b23), s["convergence_time"]))'
    ;;
  *)
    fail "$name.yaml is shipped but test_examples.sh has no checks for it: add a case that runs it and checks what its header claims"
    ;;
  esac
  echo "  $name done ($(elapsed "$t0") s)"
done
echo "PASS: test_examples (${#files[@]} scenarios, $(elapsed "$started") s)"
