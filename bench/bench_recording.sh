#!/usr/bin/env bash
# What run.mcap costs consensus-sim (docs/recording.md, "Cost"): paper case 2 (T = 0.02 s) with
# output.mcap true and false, alternated in one sitting (A B A B ...), median wall time of each;
# and run.mcap's size against the run's CSVs together. Targets: <= 15 % wall, <= 2x the CSVs.
# With --instructions (valgrind installed), also one run of each under callgrind: instructions
# per thread (the simulating thread first), which a shared machine's load does not change.
#   bench/bench_recording.sh [BUILD_DIR] [ROUNDS] [--instructions]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"; rounds="${2:-7}"; instructions="${3:-}"
sim="$build/bin/consensus-sim"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
with="$root/launch/scenarios/paper-case2-T0.02.yaml"
without="$work/without.yaml"
sed 's/^output:/output:\n  mcap: false/' "$with" >"$without"
grep -q "mcap: false" "$without"
wall() {  # wall [s] of one run of scenario $1
  local start end
  start=$(date +%s%N)
  "$sim" "$1" --out "$work/run" --overwrite --quiet >/dev/null
  end=$(date +%s%N)
  echo "scale=4; ($end - $start) / 1000000000" | bc
}
a=(); b=()
for ((i = 0; i < rounds; ++i)); do
  a+=("$(wall "$without")")
  b+=("$(wall "$with")")
done
median() { printf '%s\n' "$@" | sort -n | awk '{v[NR]=$1} END {print (NR%2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'; }
ma=$(median "${a[@]}"); mb=$(median "${b[@]}")
csv=$(cat "$work"/run/robot_*.csv | wc -c); mcap=$(wc -c <"$work/run/run.mcap")
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) CPUs"
echo "without run.mcap: ${a[*]} s (median $ma s)"
echo "with run.mcap:    ${b[*]} s (median $mb s)"
if [ "$instructions" = --instructions ]; then
  threads() {  # instructions of each thread of one run of scenario $1 under callgrind
    rm -f "$work"/cg.*
    valgrind --tool=callgrind --separate-threads=yes --callgrind-out-file="$work/cg.%p" \
      "$sim" "$1" --out "$work/run" --overwrite --quiet >/dev/null 2>&1
    for f in $(ls "$work"/cg.*-* | sort -t- -k2 -n); do awk '/^summary:/ {printf "%d ", $2}' "$f"; done
  }
  ia=($(threads "$without")); ib=($(threads "$with"))
  echo "instructions without run.mcap, per thread: ${ia[*]}"
  echo "instructions with run.mcap, per thread:    ${ib[*]}"
  awk -v a="${ia[0]}" -v b="${ib[0]}" -v t="$(echo "${ib[@]}" | tr ' ' '+' | bc)" 'BEGIN {
    printf "simulating thread %+.2f %%, all threads %+.1f %%\n", 100 * (b - a) / a, 100 * (t - a) / a }'
fi
awk -v a="$ma" -v b="$mb" -v c="$csv" -v m="$mcap" 'BEGIN {
  printf "recording costs %+.1f %% wall (target <= 15 %%)\n", 100 * (b - a) / a
  printf "run.mcap %d bytes, CSVs %d bytes: %.2fx (target <= 2x)\n", m, c, m / c
  exit !((b - a) / a <= 0.15 && m <= 2 * c)
}'
