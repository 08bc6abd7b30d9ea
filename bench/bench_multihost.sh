#!/usr/bin/env bash
# A generated N-robot scenario split over 4 "hosts" (network namespaces h1..h4 on one kernel
# bridge, addresses 10.214.0.1-4; robots in 4 equal blocks, the clock on h1), one
# consensus-launch --host hK per namespace into one shared folder, against consensus-sim:
#   bench/bench_multihost.sh [BUILD_DIR] [HORIZON_S=3] [N ...]      (default N: 24 64 128)
# Needs root (ip netns). Nothing is created in or sent from the default namespace; the
# namespaces are removed on every exit path. Prints per N: robots ready (the clock's line),
# wall of both, and whether the CSVs are byte-identical.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
default_sizes=(24 64 128)
source "$here/sizes_args.sh"
((EUID == 0)) || { echo "needs root (ip netns)"; exit 77; }
bin=$build/bin
work=$(mktemp -d /tmp/consensus-bench-mh.XXXXXX)
prefix=cnb$$
created=()
cleanup() {
  for ns in "${created[@]}"; do ip netns del "$ns" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT
source "$here/../tests/namespace_hosts.sh"
make_namespace_hosts "$prefix" 10.214.0 4 || { echo "cannot make the namespace hosts"; exit 1; }
now() { date +%s.%N; }
printf '%5s %8s %8s %8s %6s %s\n' N ready_s sim_s dist_s ratio same
for n in "${sizes[@]}"; do
  s=$work/s$n.yaml
  "$here/../tools/make-scenario" --robots "$n" --seed 7 --horizon "$horizon" --out "$s" >/dev/null
  awk -v n="$n" '{print} /^  - id: [0-9]+$/ {id = $3; printf "    host: h%d\n", int((id - 1) * 4 / n) + 1}' \
    "$s" >"$s.tmp" && mv "$s.tmp" "$s"
  printf 'hosts:\n' >>"$s"
  for k in 1 2 3 4; do printf '  - {name: h%d, address: 10.214.0.%d}\n' "$k" "$k" >>"$s"; done
  printf 'clock_host: h1\n' >>"$s"
  t0=$(now)
  "$bin/consensus-sim" "$s" --out "$work/ref$n" >"$work/ref$n.log" 2>&1
  t1=$(now)
  run_id=$((RANDOM * 32768 + RANDOM + 1))
  pids=()
  for k in 1 2 3 4; do
    timeout --kill-after=5 600 ip netns exec "$prefix-h$k" "$bin/consensus-launch" "$s" --host "h$k" \
      --run-id "$run_id" --out "$work/run$n" >"$work/h$k-$n.log" 2>&1 &
    pids+=($!)
  done
  failed=""
  for k in 1 2 3 4; do
    wait "${pids[$((k - 1))]}" || failed+=" h$k: $(tail -n 2 "$work/h$k-$n.log" | tr '\n' ' ')"
  done
  t2=$(now)
  ready=$(grep -m1 -oE 'ready after [0-9.]+ s' "$work/h1-$n.log" | grep -oE '[0-9.]+' || echo -)
  same=yes
  for f in "$work/ref$n"/robot_*.csv; do cmp -s "$f" "$work/run$n/$(basename "$f")" || same=no; done
  [[ -z $failed ]] || same="FAILED:$failed"
  awk -v n="$n" -v r="$ready" -v a="$(echo "$t1 - $t0" | bc)" -v b="$(echo "$t2 - $t1" | bc)" \
    -v same="$same" 'BEGIN {printf "%5d %8s %8.2f %8.2f %6.1f %s\n", n, r, a, b, b / a, same}'
  rm -rf "$work/ref$n" "$work/run$n"
done
