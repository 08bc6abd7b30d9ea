#!/usr/bin/env bash
# Real-time mode measured (docs/hardware.md, "Real-time figures"):
#   bench/bench_realtime.sh [BUILD_DIR] [HORIZON_S]
# 1 kHz sampled-data runs against the wall clock (consensus-launch --realtime), HORIZON_S
# (default 20) simulated = wall seconds each:
#   - paper case 2 (T = 0.02 s, 6 robots) with analytic arms inside the agents, and with link
#     robots (6 consensus-robot processes on their own clocks),
#   - 12, 18 and 24 generated robots (tools/make-scenario, delays 20 steps), analytic,
#   - case 2 again, analytic and link (also with a 200-period robot watchdog), next to a CPU
#     hog: one busy loop per CPU at normal priority (the agents ask for SCHED_FIFO; where
#     granted they preempt it).
# One line per run from its summary.json: consensus (final spread), deadline misses, period
# jitter and one-way latency (worst robot / edge), late samples, the robots' late commands and
# watchdog trips. Figures depend on whatever else runs on the machine: say what did.
set -uo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
horizon="${2:-20}"
launch="$build/bin/consensus-launch"
work="$(mktemp -d)"
hogs=()
stop_hogs() { for pid in "${hogs[@]}"; do kill "$pid" 2>/dev/null; done; hogs=(); }
trap 'stop_hogs; rm -rf "$work"' EXIT

sampled() {  # sampled SOURCE DEST BACKEND: a 1 kHz sampled-data copy with the given horizon
  sed -E -e "s/^gravity: ([0-9.]*).*/gravity: \1\ncontrol: {mode: sampled}\nhardware: {backend: $3}/" \
    -e "s/^  horizon: [0-9.]+/  horizon: $horizon/" -e "s/^  checkpoints: .*/  checkpoints: [1]/" \
    "$1" >"$2"
}

report() {  # report LABEL DIR LOG
  python3 - "$1" "$2/summary.json" "$3" <<'PY'
import json, sys
label, path, log = sys.argv[1:4]
try:
    s = json.load(open(path))
except Exception:
    tail = open(log).read().strip().splitlines()[-1:]
    print(f"{label:<26} no summary: {tail}")
    sys.exit(0)
if s["status"] != "completed":
    print(f"{label:<26} {s['status']:<9} {s.get('failure', '')[:150]}")
    sys.exit(0)
rt = s.get("realtime", {})
jit = max((r["realtime"]["period_jitter"]["p50_s"] for r in s["robots"] if "realtime" in r), default=0)
lat50 = max((e["latency"]["p50_s"] for r in s["robots"] if "realtime" in r for e in r["realtime"]["edges"]), default=0)
print(f"{label:<26} {s['status']:<9} {s['final_spread']:9.2e} {rt.get('deadline_misses', 0):6d} "
      f"{100 * rt.get('deadline_miss_fraction', 0):6.3f} "
      f"{1e3 * jit:6.3f} {1e3 * rt.get('worst_period_jitter_p99_s', 0):6.3f} {1e3 * rt.get('worst_period_jitter_max_s', 0):7.2f} "
      f"{1e3 * lat50:6.3f} {1e3 * rt.get('worst_latency_p99_s', 0):6.3f} {1e3 * rt.get('worst_latency_max_s', 0):7.2f} "
      f"{rt.get('late_samples', 0):7d} {rt.get('robot_late_commands', 0):6d} {rt.get('robot_watchdog_trips', 0):3d}")
PY
}

run() {  # run LABEL SCENARIO
  "$launch" "$2" --out "$work/$1" --realtime --overwrite --ignore-check >"$work/$1.log" 2>&1
  report "$1" "$work/$1" "$work/$1.log"
}

echo "host: $(nproc) CPUs, load average $(cut -d' ' -f1-3 /proc/loadavg) at the start, $(uname -r)"
printf '%-26s %-9s %9s %6s %6s %6s %6s %7s %6s %6s %7s %7s %6s %3s\n' run status spread misses "miss%" \
  "jit50" "jit99" "jitmax" "lat50" "lat99" "latmax" late "lateC" "wd"
echo "(times in ms: jitter and latency p50 / p99 / max, worst robot or edge; lateC: robots' late commands; wd: watchdog trips)"
sampled "$root/launch/scenarios/paper-case2-T0.02.yaml" "$work/case2-analytic.yaml" analytic
sampled "$root/launch/scenarios/paper-case2-T0.02.yaml" "$work/case2-link.yaml" link
run case2-6-analytic "$work/case2-analytic.yaml"
run case2-6-link "$work/case2-link.yaml"
# A robot watchdog of 200 periods (0.2 s) instead of the default 20: the run survives the
# stalls of a shared machine and shows them in the figures.
sed "s/backend: link}/backend: link, watchdog_periods: 200}/" "$work/case2-link.yaml" >"$work/case2-link-wd200.yaml"
run case2-6-link-wd200 "$work/case2-link-wd200.yaml"
for n in 12 18 24; do
  "$root/tools/make-scenario" --robots "$n" --delays 20 --horizon "$horizon" --out "$work/gen$n.src.yaml"
  sampled "$work/gen$n.src.yaml" "$work/gen$n.yaml" analytic
  run "gen-$n-analytic" "$work/gen$n.yaml"
done
for ((c = 0; c < $(nproc); c++)); do
  (while :; do :; done) &
  hogs+=($!)
done
run case2-6-analytic+hog "$work/case2-analytic.yaml"
run case2-6-link+hog "$work/case2-link.yaml"
run case2-6-link-wd200+hog "$work/case2-link-wd200.yaml"
stop_hogs
echo "host: load average $(cut -d' ' -f1-3 /proc/loadavg) at the end"
