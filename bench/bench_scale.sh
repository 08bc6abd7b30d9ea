#!/usr/bin/env bash
# Scaling of the distributed runtime on this machine, measured in one run of this script:
#   bench/bench_scale.sh [BUILD_DIR] [HORIZON_S] [N ...]     (default: build 3 6 12 24 48 64 96 128)
#   DELAYS=5,13,40 bench/bench_scale.sh ...   edge delays drawn from DELAYS (steps) instead of
#                                             make-scenario's default 0,5,13,40
# For each N a tools/make-scenario graph (ring + N/2 chords, seed 7) runs in consensus-sim and
# in consensus-launch (clock + N agent processes over Cyclone on loopback, default timeouts).
# Prints per N: robots ready after spawn (the clock's line), wall of both and their ratio, wall
# per simulated second, CPU seconds (user+sys of the launcher and all its children), mean RSS of
# an agent process (sampled mid-run), DDS messages per step as the agents counted them (sample
# messages written, each batching one or more steps, and their deliveries: one sample topic per
# edge with one reader, so each write is one delivery; + progress/grant per window), and whether
# the CSVs match byte for byte. Other work on the
# machine changes the figures: say so when quoting them.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
default_sizes=(6 12 24 48 64 96 128)
source "$here/sizes_args.sh"
bin=$build/bin
work=$(mktemp -d /tmp/consensus-bench-scale.XXXXXX)
trap 'rm -rf "$work"' EXIT
now() { date +%s.%N; }

printf '%5s %8s %8s %8s %6s %9s %8s %8s %8s %10s %10s %s\n' N ready_s sim_s dist_s ratio s_per_sim cpu_s agent_MB clock_MB samples/st deliv/st same
for n in "${sizes[@]}"; do
  scenario=$work/s$n.yaml
  "$here/../tools/make-scenario" --robots "$n" --seed 7 --horizon "$horizon" \
    ${DELAYS:+--delays "$DELAYS"} --out "$scenario" >/dev/null
  t0=$(now)
  "$bin/consensus-sim" "$scenario" --out "$work/ref$n" >"$work/ref$n.log" 2>&1
  t1=$(now)
  # CONSENSUS_TRACE: each agent logs how many sample messages it wrote (each to one reader).
  CONSENSUS_TRACE=1 /usr/bin/time -f '%U %S' -o "$work/cpu$n" "$bin/consensus-launch" "$scenario" --out "$work/run$n" \
    >"$work/run$n.log" 2>&1 &
  pid=$!
  rss="" clock_rss=""
  # Mean agent RSS once all are ready (the clock has printed its line), sampled once.
  while kill -0 "$pid" 2>/dev/null; do
    if grep -q "robots ready after" "$work/run$n.log"; then
      agents=$(pgrep -d, -f "consensus-agent .*$work/run$n" || true)
      # || true: with a short horizon the agents may be gone before ps looks (set -e, pipefail)
      [[ -n $agents ]] && rss=$(ps -o rss= -p "$agents" | awk '{s += $1; k++} END {if (k) printf "%.1f", s / k / 1024}' || true)
      clock_pid=$(pgrep -f "consensus-clock .*$work/run$n" | head -n 1 || true)
      [[ -n $clock_pid ]] && clock_rss=$(ps -o rss= -p "$clock_pid" | awk '{printf "%.1f", $1 / 1024}' || true)
      break
    fi
    sleep 0.05
  done
  status=0
  wait "$pid" || status=$?
  t2=$(now)
  ready=$(grep -m1 -oE 'ready after [0-9.]+ s' "$work/run$n.log" | grep -oE '[0-9.]+' || echo -)
  window=$(grep -m1 -oE 'window [0-9]+ steps' "$work/run$n.log" | grep -oE '[0-9]+' || echo 1000)
  same=no
  if ((status == 0)); then
    same=yes
    for f in "$work/ref$n"/robot_*.csv; do
      cmp -s "$f" "$work/run$n/$(basename "$f")" || same=no
    done
  else
    same="FAILED($status): $(tail -n 2 "$work/run$n.log" | tr '\n' ' ')"
  fi
  read -r user sys < <(tail -n 1 "$work/cpu$n") || true  # after "Command exited ..." if any
  read -r written delivered < <(sed -nE 's/.* ([0-9]+) sample messages, one reader each.*/\1/p' \
    "$work/run$n.log" | awk '{w += $1} END {print w + 0, w + 0}')
  awk -v n="$n" -v ready="$ready" -v sim="$(echo "$t1 - $t0" | bc)" -v dist="$(echo "$t2 - $t1" | bc)" \
    -v h="$horizon" -v cpu="$(echo "${user:-0} + ${sys:-0}" | bc)" -v rss="${rss:--}" -v crss="${clock_rss:--}" \
    -v w="$window" -v same="$same" -v written="$written" -v delivered="$delivered" 'BEGIN {
      steps = h * 1000  # make-scenario: 1 ms steps
      printf "%5d %8s %8.2f %8.2f %6.1f %9.2f %8.1f %8s %8s %10.1f %10.1f %s\n", n, ready, sim, dist,
        dist / sim, dist / h, cpu, rss, crss, written / steps, delivered / steps + (n + 1) / w, same }'
  rm -rf "$work/ref$n" "$work/run$n"
done
