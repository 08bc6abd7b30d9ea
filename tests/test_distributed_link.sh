#!/bin/bash
# Link robots: 1 clock + 6 agents + 6 consensus-robot processes (the stand-ins for the arms'
# controller boxes, on 127.0.0.1) reproduce the in-process sampled analytic run byte for byte,
# because lockstep makes the link deterministic; and a consensus-robot killed mid-run stops the
# run with its name.
# Usage: test_distributed_link.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"

started=$(now_ms)
sampled() {  # sampled SOURCE DEST BACKEND
  sed -e "s/^gravity: \([0-9.]*\).*/gravity: \1\ncontrol: {mode: sampled}\nhardware: {backend: $3}/" \
    "$1" >"$2"
  grep -q "backend: $3" "$2" || fail "could not make $2 sampled"
}

shorten "$scenarios/paper-case2-T0.02.yaml" "$work/short.yaml" 2.0 "[1, 2]"
sampled "$work/short.yaml" "$work/analytic.yaml" analytic
sampled "$work/short.yaml" "$work/link.yaml" link
reference "$work/analytic.yaml" "$work/analytic.ref"
t0=$(now_ms)
distributed "$work/link.yaml" "$work/link"
ran_as_processes "$work/link" 6
same_csvs "$work/analytic.ref" "$work/link" "link robots, analytic physics, no noise ($(elapsed "$t0") s)"
for id in 1 2 3 4 5 6; do
  counters=$work/link/robot_${id}_link.json
  [[ -s $counters ]] || fail "consensus-robot $id wrote no counters"
  grep -q '"accepted": *2000' "$counters" || fail "robot $id: not 2000 commands accepted: $(cat "$counters")"
done
echo "  every consensus-robot accepted 2000 commands and wrote its counters"
for id in 1 2 3 4 5 6; do  # the agent's side: 2001 states (step 0 to 2000), none lost
  python3 - "$work/link/robot_$id.json" <<'PY' || fail "robot $id: the agent's link counters are wrong"
import json, sys
link = json.load(open(sys.argv[1]))["link"]
assert link["accepted"] == 2001 and link["lost"] == 0 and link["success_rate_last_100"] == 1.0, link
PY
done
echo "  every agent accepted 2001 states, success rate over the last 100 cycles 1.0"

# MuJoCo physics behind the link equals the in-process MuJoCo sampled run.
sampled "$work/short.yaml" "$work/mujoco.yaml" mujoco
sed "s/backend: link/backend: link, physics: mujoco/" "$work/link.yaml" >"$work/link-mujoco.yaml"
reference "$work/mujoco.yaml" "$work/mujoco.ref"
distributed "$work/link-mujoco.yaml" "$work/link-mujoco"
same_csvs "$work/mujoco.ref" "$work/link-mujoco" "link robots with MuJoCo physics"

# Encoder quantisation and seeded noise: the same seed gives the same run, another seed another.
for seed in 7 7b 8; do
  sed "s/backend: link/backend: link, encoder_resolution: 1.0e-5, encoder_noise: 1.0e-4, noise_seed: ${seed%b}/" \
    "$work/link.yaml" >"$work/noise-$seed.yaml"
  distributed "$work/noise-$seed.yaml" "$work/noise-$seed"
done
same_csvs "$work/noise-7" "$work/noise-7b" "encoder noise, seed 7 twice"
if cmp -s "$work/noise-7/robot_1.csv" "$work/noise-8/robot_1.csv"; then fail "seeds 7 and 8 gave the same noise"; fi
if cmp -s "$work/noise-7/robot_1.csv" "$work/link/robot_1.csv"; then fail "the encoder noise changed nothing"; fi
echo "  seed 8 differs from seed 7, and both from the noise-free run"

# A torque limit below the transient's peak (117 N m): the robot side clamps and counts.
sed "s/backend: link/backend: link, torque_limit: 20/" "$work/link.yaml" >"$work/limited.yaml"
distributed "$work/limited.yaml" "$work/limited"
python3 - "$work/limited" <<'PY' || fail "no robot side counted a clamp under a 20 N m limit"
import json, sys
clamps = [json.load(open(f"{sys.argv[1]}/robot_{i}_link.json"))["clamps"] for i in range(1, 7)]
assert sum(clamps) > 0, clamps
print("  torque limit 20 N m: clamps per robot", clamps)
PY

# A driver address where nothing answers: the agent fails the run naming the robot and address,
# and that, its own reason, is the run's failure in summary.json. The driver's key file is
# checked: readable by others, it is refused by the agent, named, and the run fails.
silent_port=$(python3 -c 'import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
(umask 077 && python3 -c 'import os; print(os.urandom(32).hex())' >"$work/robot3.key")
python3 - "$work/link.yaml" "$work/silent.yaml" "$silent_port" "$work/robot3.key" <<'PY'
import sys
text = open(sys.argv[1]).read()
marker = "  - id: 3\n    links: [{mass: 1.5, length: 1.1}, {mass: 0.9, length: 0.9}]\n    q0: [0.3, 1.4]\n    ahat0: [1.0, 0.25, 0.15]\n"
assert marker in text, "robot 3 of case 2 not found"
open(sys.argv[2], "w").write(text.replace(marker, marker + "    hardware: {backend: link, address: \"127.0.0.1:" + sys.argv[3] + "\", key_file: \"" + sys.argv[4] + "\", link_timeout: 0.5}\n"))
PY
chmod 644 "$work/robot3.key"
status=0
timeout --kill-after=5 60 "$launch" "$work/silent.yaml" --out "$work/loose-key" >"$work/loose-key.log" 2>&1 || status=$?
((status != 0)) || fail "the run succeeded with a key file readable by others"
grep -q "link key file $work/robot3.key is accessible to group or others (mode 0644)" "$work/loose-key.log" ||
  fail "the loose key file was not named: $(tail -n 8 "$work/loose-key.log")"
echo "  loose key file refused: $(grep -m1 'link key file' "$work/loose-key.log")"
chmod 600 "$work/robot3.key"
status=0
timeout --kill-after=5 60 "$launch" "$work/silent.yaml" --out "$work/silent" >"$work/silent.log" 2>&1 || status=$?
((status != 0)) || fail "the run succeeded without robot 3's driver"
grep -q "consensus-agent: robot 3 (127.0.0.1:$silent_port): sent no state for 0.5 s" "$work/silent.log" ||
  fail "the silent robot was not named: $(tail -n 8 "$work/silent.log")"
echo "  silent driver: $(grep -m1 'sent no state' "$work/silent.log")"
python3 - "$work/silent/summary.json" "$silent_port" <<'PY' || fail "summary.json does not give the agent's own reason"
import json, sys
s = json.load(open(sys.argv[1]))
want = "robot 3 (127.0.0.1:%s): sent no state for 0.5 s" % sys.argv[2]
assert s["status"] == "failed" and want in s["failure"] and "interrupted" not in s["failure"], s["failure"]
print("  summary.json: " + s["failure"])
PY

# Kill one robot side mid-run: the launcher names it, the run fails, nothing is left running.
sampled "$scenarios/paper-case2-T0.02.yaml" "$work/long.yaml" link
status=0
timeout --kill-after=5 120 "$launch" "$work/long.yaml" --out "$work/killed" >"$work/killed.log" 2>&1 &
launcher=$!
victim=""
for _ in $(seq 1 400); do
  victim=$(pgrep -f -- "consensus-robot $work/long.yaml --id 3 " || true)
  [[ -n $victim ]] && grep -q "launch: run" "$work/killed.log" && break
  sleep 0.025
done
[[ -n $victim ]] || fail "consensus-robot 3 never started: $(tail -n 5 "$work/killed.log")"
sleep 0.2
kill -9 "$victim"
wait "$launcher" || status=$?
((status != 0)) || fail "the run succeeded although consensus-robot 3 was killed"
grep -q "run failed: consensus-robot 3 (pid $victim) was killed by signal 9" "$work/killed.log" ||
  fail "the launcher did not name the killed robot: $(tail -n 8 "$work/killed.log")"
echo "  killed consensus-robot 3: $(grep 'run failed' "$work/killed.log")"
left=$(pgrep -af -- "$work/long.yaml" || true)
[[ -z $left ]] || fail "processes left running: $left"
echo "PASS: test_distributed_link ($(elapsed "$started") s)"
