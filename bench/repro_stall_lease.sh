#!/usr/bin/env bash
# Reproduction of what a stalled agent process does to a lockstep run (docs/architecture.md,
# "Topics and QoS"): paper case 2 shortened to 4 s with a barrier every step, as
# consensus-launch runs it; robot 4 (the writer of the stream 4 -> 5) is stopped with SIGSTOP
# for STALL seconds once it is ready, then continued, as a starved process on an overloaded host
# would be. A stall longer than the participant lease drops DDS matches of a live process: what a
# writer had not had acknowledged is gone, and a stream jumps ("samples missing"), or another
# lost match ("the clock is gone", a second writer) ends the run. The lease is longer than the
# clock's silence limit (1.5 s) for that reason: a shorter stall must complete, a longer one
# fail naming the silent robot ("robot 4 went silent ...").
#   bench/repro_stall_lease.sh [BUILD_DIR] [STALL_S=1.2] [TRIES=3]
# Prints per try how the run ended. Exit 0 whatever happened; the report is the output.
set -uo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
build=$(cd "${1:-$here/../build}" && pwd)
stall=${2:-1.2}
tries=${3:-3}
work=$(mktemp -d /tmp/consensus-stall.XXXXXX)
trap 'rm -rf "$work"' EXIT
sed -E -e 's/^  horizon: [0-9.]+/  horizon: 4.0/' -e 's/^  checkpoints: .*/  checkpoints: [1, 2, 4]/' \
  "$here/../launch/scenarios/paper-case2-T1.yaml" >"$work/case2.yaml"
for ((try = 1; try <= tries; try++)); do
  out=$work/run$try
  CONSENSUS_TRACE=1 timeout --kill-after=5 120 "$build/bin/consensus-launch" "$work/case2.yaml" \
    --out "$out" --window 1 >"$out.log" 2>&1 &
  launcher=$!
  for ((i = 0; i < 6000; i++)); do
    grep -q "robot 4 ready" "$out.log" 2>/dev/null && break
    kill -0 "$launcher" 2>/dev/null || break
    sleep 0.001
  done
  agent=$(pgrep -f -- "consensus-agent .* --id 4 --out $out" | head -n 1)  # the path is ours
  if [[ -n $agent ]]; then
    kill -STOP "$agent"
    sleep "$stall"
    kill -CONT "$agent"
  fi
  status=0
  wait "$launcher" || status=$?
  ended=$(grep -v '^trace' "$out.log" | grep -m1 -E 'run failed|run complete' || true)
  echo "try $try, robot 4 stalled ${stall} s: launcher exit $status: ${ended:-see $out.log}"
  grep -h -E 'DDS lost|stream is at step' "$out.log" | sed 's/^/    /' | head -n 4
done
