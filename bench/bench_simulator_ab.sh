#!/usr/bin/env bash
# The reference simulator's speed as the consensus-sim program gives it, this build against
# another (docs/scaling.md, "The reference simulator"): the three paper cases with run.mcap off
# (its writer thread is recording, not simulation), the two builds alternating round by round
# so that a shared machine's load falls on both alike. Per build and case: the lowest and the
# median wall and CPU time (user + system) of the rounds, and x real time (the horizon over
# that time). Target: >= 250x on one core. Without BASE_BUILD, this build alone.
#   bench/bench_simulator_ab.sh [BUILD_DIR] [ROUNDS (default 9)] [BASE_BUILD]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"; rounds="${2:-9}"; base="${3:-}"
for b in "$build" ${base:+"$base"}; do
  [[ -x $b/bin/consensus-sim ]] || { echo "no $b/bin/consensus-sim: build it first" >&2; exit 1; }
done
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cases=(paper-case1 paper-case2-T0.02 paper-case2-T1)
declare -A horizon
for c in "${cases[@]}"; do
  sed 's/^output:/output:\n  mcap: false/' "$root/launch/scenarios/$c.yaml" >"$work/$c.yaml"
  grep -q "mcap: false" "$work/$c.yaml"
  horizon[$c]=$(awk '/^  horizon:/ { print $2; exit }' "$work/$c.yaml")
done

declare -A wall cpu
run() {  # run KEY BUILD CASE: appends its wall time and its CPU time (user + system) [s]
  local TIMEFORMAT='%3R %3U %3S' e u s
  { time "$2/bin/consensus-sim" "$work/$3.yaml" --out "$work/run" --overwrite -q >/dev/null; } \
    2>"$work/time"
  read -r e u s <"$work/time"
  wall[$1]+="$e "
  cpu[$1]+="$(awk -v u="$u" -v s="$s" 'BEGIN { printf "%.3f", u + s }') "
}
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) CPUs, $rounds rounds"
for ((i = 0; i < rounds; ++i)); do
  for c in "${cases[@]}"; do
    run "this $c" "$build" "$c"
    [[ -z $base ]] || run "base $c" "$base" "$c"
  done
done
echo "load average after:  $(cut -d' ' -f1-3 /proc/loadavg)"
stat() {  # stat min|median < numbers
  tr ' ' '\n' | sed '/^$/d' | sort -n |
    awk -v what="$1" '{v[NR]=$1} END {print (what == "min") ? v[1] : (NR%2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'
}
factor() { awk -v h="$1" -v t="$2" 'BEGIN { printf "%.0fx", h / t }'; }
printf '%-5s %-18s %-26s %-26s\n' build case "wall min / median [s]" "CPU min / median [s]"
for c in "${cases[@]}"; do
  for who in this ${base:+base}; do
    k="$who $c"
    wmin=$(stat min <<<"${wall[$k]}"); wmed=$(stat median <<<"${wall[$k]}")
    cmin=$(stat min <<<"${cpu[$k]}"); cmed=$(stat median <<<"${cpu[$k]}")
    printf '%-5s %-18s %-26s %-26s\n' "$who" "$c" \
      "$wmin / $wmed ($(factor "${horizon[$c]}" "$wmin") / $(factor "${horizon[$c]}" "$wmed"))" \
      "$cmin / $cmed ($(factor "${horizon[$c]}" "$cmin") / $(factor "${horizon[$c]}" "$cmed"))"
  done
done
