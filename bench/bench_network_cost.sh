#!/usr/bin/env bash
# What a network model costs the whole consensus-sim program (docs/networks.md, "Speed"): paper
# case 2 (T = 0.02 s) as shipped against the same scenario with the network study's speed model
# (uniform jitter 0..50 ms + 25 % Bernoulli loss on every edge), run.mcap on as by default, and
# the same pair with output.mcap: false. The runs alternate (plain, model, plain, model, ...) in
# one sitting so that a shared machine's load falls on both alike; the medians of wall time and
# of CPU time (user + system, both threads) are compared. Target: a model costs <= 10 %.
# With BASE_BUILD, that build's consensus-sim runs the model scenario in the same rounds (an A/B
# of two builds, e.g. before and after a change). Then, where valgrind is installed (and not
# INSTRUCTIONS=0), each scenario's instruction count, which no load changes.
#   bench/bench_network_cost.sh [BUILD_DIR] [ROUNDS (default 9)] [BASE_BUILD]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"; rounds="${2:-9}"; base="${3:-}"
sim="$build/bin/consensus-sim"
[[ -x $sim ]] || { echo "no $sim: build the consensus-sim target first" >&2; exit 1; }
[[ -z $base || -x $base/bin/consensus-sim ]] || { echo "no $base/bin/consensus-sim" >&2; exit 1; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
model='{jitter: {distribution: uniform, max: 0.05}, loss: {model: bernoulli, p: 0.25}}'
cp "$root/launch/scenarios/paper-case2-T0.02.yaml" "$work/plain.yaml"
sed -e "s/^graph:.*/graph:\n  network: $model/" "$work/plain.yaml" >"$work/model.yaml"
for s in plain model; do
  sed 's/^output:/output:\n  mcap: false/' "$work/$s.yaml" >"$work/$s-nomcap.yaml"
done
grep -q "^  network: {jitter" "$work/model.yaml" && grep -q "mcap: false" "$work/model-nomcap.yaml"

declare -A wall cpu
run() {  # run NAME BINARY YAML: appends its wall time and its CPU time (user + system) [s]
  local TIMEFORMAT='%3R %3U %3S' e u s
  { time "$2" "$3" --out "$work/run" --overwrite -q --ignore-check >/dev/null 2>&1; } 2>"$work/time"
  read -r e u s <"$work/time"
  wall[$1]+="$e "
  cpu[$1]+="$(echo "$u + $s" | bc) "
}
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) CPUs, $rounds rounds"
for ((i = 0; i < rounds; ++i)); do
  run plain "$sim" "$work/plain.yaml"
  run model "$sim" "$work/model.yaml"
  [[ -z $base ]] || run base-model "$base/bin/consensus-sim" "$work/model.yaml"
  run plain-nomcap "$sim" "$work/plain-nomcap.yaml"
  run model-nomcap "$sim" "$work/model-nomcap.yaml"
done
echo "load average after:  $(cut -d' ' -f1-3 /proc/loadavg)"
median() { tr ' ' '\n' | sed '/^$/d' | sort -n | awk '{v[NR]=$1} END {print (NR%2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'; }
declare -A mw mc
for k in plain model plain-nomcap model-nomcap ${base:+base-model}; do
  mw[$k]=$(median <<<"${wall[$k]}"); mc[$k]=$(median <<<"${cpu[$k]}")
  printf '%-13s wall %s s (median %s), CPU %s s (median %s)\n' "$k" "${wall[$k]}" "${mw[$k]}" \
    "${cpu[$k]}" "${mc[$k]}"
done
cost() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%+.1f %%", 100 * (b - a) / a }'; }
echo "a model costs, run.mcap on:  wall $(cost "${mw[plain]}" "${mw[model]}"), CPU $(cost "${mc[plain]}" "${mc[model]}") (target <= 10 %)"
echo "a model costs, run.mcap off: wall $(cost "${mw[plain-nomcap]}" "${mw[model-nomcap]}"), CPU $(cost "${mc[plain-nomcap]}" "${mc[model-nomcap]}")"
echo "run.mcap costs, with a model: wall $(cost "${mw[model-nomcap]}" "${mw[model]}"), CPU $(cost "${mc[model-nomcap]}" "${mc[model]}")"
[[ -z $base ]] || echo "this build against $base, with a model: wall $(cost "${mw[base-model]}" "${mw[model]}"), CPU $(cost "${mc[base-model]}" "${mc[model]}")"
# Instructions (valgrind's callgrind, one run each) do not depend on the machine's load: the
# program's total and the simulating thread's part (the total without run.mcap's writer thread).
if command -v valgrind >/dev/null && [[ ${INSTRUCTIONS:-1} == 1 ]]; then
  declare -A ir sim_ir
  for k in plain model plain-nomcap model-nomcap; do
    valgrind --tool=callgrind --callgrind-out-file="$work/cg.$k" "$sim" "$work/$k.yaml" \
      --out "$work/run" --overwrite -q --ignore-check >/dev/null 2>&1
    ir[$k]=$(callgrind_annotate "$work/cg.$k" 2>/dev/null | awk '/PROGRAM TOTALS/ { gsub(",", "", $1); print $1 }')
    writer=$(callgrind_annotate --inclusive=yes "$work/cg.$k" 2>/dev/null |
      awk '/McapWriter::work\(\)/ && !n++ { gsub(",", "", $1); print $1 }')
    sim_ir[$k]=$((ir[$k] - ${writer:-0}))
    printf '%-13s instructions %d M, simulating thread %d M\n' "$k" $((ir[$k] / 1000000)) $((sim_ir[$k] / 1000000))
  done
  echo "a model costs, run.mcap on:  instructions $(cost "${ir[plain]}" "${ir[model]}"), simulating thread $(cost "${sim_ir[plain]}" "${sim_ir[model]}")"
  echo "a model costs, run.mcap off: instructions $(cost "${ir[plain-nomcap]}" "${ir[model-nomcap]}")"
  echo "run.mcap costs, with a model: instructions $(cost "${ir[model-nomcap]}" "${ir[model]}"), simulating thread $(cost "${sim_ir[model-nomcap]}" "${sim_ir[model]}")"
else
  echo "(no valgrind, or INSTRUCTIONS=0: no instruction counts)"
fi
echo "wall medians: ${mw[plain]} s without a model, ${mw[model]} s with one"
awk -v a="${mw[plain]}" -v b="${mw[model]}" 'BEGIN { exit !((b - a) / a <= 0.10) }'
