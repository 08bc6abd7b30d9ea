#!/usr/bin/env bash
# Reproduction of the libddsc crash of docs/scaling.md: N agents + the clock of a tools/make-scenario graph
# started by hand with ONE all-to-all discovery config (ParticipantIndex auto, peer 127.0.0.1 on
# every index: the layout before discovery followed the graph), timeouts 150 s, lease LEASE.
#   bench/repro_ddsc_crash.sh [BUILD_DIR] [N=64] [LEASE_MS=1000] [TRIES=3]
# Prints per try how the clock and each agent ended (a signal by name), and where the core of a
# crash is if one was written. Exit 0 whatever happened; the report is the output.
set -uo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
build=$(cd "${1:-$here/../build}" && pwd)
n=${2:-64}
lease=${3:-1000}
tries=${4:-3}
work=$(mktemp -d /tmp/consensus-ddsc-crash.XXXXXX)
source "$here/../tests/hand_started_config.sh"
"$here/../tools/make-scenario" --robots "$n" --seed 7 --horizon 3 --out "$work/s.yaml" >/dev/null
for ((try = 1; try <= tries; try++)); do
  run_id=$((($$ << 16) + RANDOM + 1))
  domain=$((1 + run_id % 200))
  hand_started_config "$work/dds.xml" "consensus-crash-$run_id" $((n + 8)) "$lease"
  common=(--run-id "$run_id" --domain "$domain" --dds-config "$work/dds.xml"
    --discovery-timeout 150 --stall-timeout 150)
  rm -rf "$work/out" && mkdir -p "$work/out"
  started=$(date +%s.%N)
  timeout -s KILL 200 "$build/bin/consensus-clock" "$work/s.yaml" --quiet "${common[@]}" \
    >"$work/clock.log" 2>&1 &
  pids=($!)
  for ((id = 1; id <= n; id++)); do
    timeout -s KILL 200 "$build/bin/consensus-agent" "$work/s.yaml" --id "$id" --out "$work/out" \
      "${common[@]}" >"$work/agent$id.log" 2>&1 &
    pids+=($!)
  done
  declare -A ends=()
  for ((k = 0; k <= n; k++)); do
    status=0
    wait "${pids[$k]}" || status=$?
    if ((status > 128)); then what="signal $(kill -l $((status - 128)))"; else what="exit $status"; fi
    ends[$what]=$((${ends[$what]:-0} + 1))
    ((k == 0)) && clock_end=$what
  done
  printf 'try %d (N=%d, lease %d ms): %.1f s; clock: %s; all: ' "$try" "$n" "$lease" \
    "$(echo "$(date +%s.%N) - $started" | bc)" "$clock_end"
  for what in "${!ends[@]}"; do printf '%s x%d; ' "$what" "${ends[$what]}"; done
  echo
  # The most frequent reasons, robot ids and numbers folded.
  cat "$work"/agent*.log "$work/clock.log" | grep -E "^consensus-(agent|clock)" |
    sed -E 's/[0-9]+(\.[0-9]+)?/#/g' | sort | uniq -c | sort -rn | head -n 4 | cut -c1-220
  unset ends
done
rm -rf "$work"
