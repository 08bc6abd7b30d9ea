#!/bin/bash
# Two distributed runs started at the same moment on this machine do not interfere: both succeed
# and both reproduce consensus-sim. Pairs: two different scenarios, and the same scenario twice
# (identical topic names and scenario hashes, kept apart only by the run id).
#   test_distributed_concurrent.sh SIM LAUNCH CLOCK AGENT SOURCE_DIR [same-domain]
# With "same-domain" the two runs get run ids 5 and 2205, which the launcher maps to one DDS domain
# (1 + id % 220, and % 200 before): the case random run ids hit once in a few hundred pairs.
# The test reads the domains the launchers recorded in run.json and fails if they differ, so a
# change of the mapping cannot turn it into a second copy of the random case.
source "$(dirname "${BASH_SOURCE[0]}")/distributed_common.sh"
mode=${6:-random}

started=$(now_ms)
shorten "$scenarios/paper-case1.yaml" "$work/case1-short.yaml" 2.0 "[1, 2]"
shorten "$scenarios/paper-case2-T0.02.yaml" "$work/case2-short.yaml" 2.0 "[1, 2]"
reference "$work/case1-short.yaml" "$work/case1.ref"
reference "$work/case2-short.yaml" "$work/case2.ref"

ids_a=() ids_b=()
if [[ $mode == same-domain ]]; then
  ids_a=(--run-id 5) ids_b=(--run-id 2205)
fi

# domain_of RUN_DIR: the DDS domain the launcher recorded in run.json.
domain_of() {
  sed -nE 's/.*"domain": ([0-9]+).*/\1/p' "$1/run.json" | head -n 1
}

# together NAME SCENARIO_A REF_A SCENARIO_B REF_B: both launchers start at once.
together() {
  local name=$1 sa=$2 ra=$3 sb=$4 rb=$5 t0 status_a=0 status_b=0
  t0=$(now_ms)
  timeout --kill-after=5 120 "$launch" "$sa" --out "$work/$name.a" "${ids_a[@]}" >"$work/$name.a.log" 2>&1 &
  local a=$!
  timeout --kill-after=5 120 "$launch" "$sb" --out "$work/$name.b" "${ids_b[@]}" >"$work/$name.b.log" 2>&1 &
  local b=$!
  wait "$a" || status_a=$?
  wait "$b" || status_b=$?
  ((status_a == 0)) || fail "$name: run a exited with $status_a: $(tail -n 12 "$work/$name.a.log")"
  ((status_b == 0)) || fail "$name: run b exited with $status_b: $(tail -n 12 "$work/$name.b.log")"
  local da db
  da=$(domain_of "$work/$name.a") db=$(domain_of "$work/$name.b")
  [[ -n $da && -n $db ]] || fail "$name: run.json lacks the DDS domain ('$da', '$db')"
  if [[ $mode == same-domain ]]; then
    [[ $da == "$db" ]] ||
      fail "$name: run ids ${ids_a[1]} and ${ids_b[1]} now map to domains $da and $db: pick ids that share one"
    echo "  $name: both runs in DDS domain $da"
  fi
  loopback_only "$work/$name.a/dds.xml"
  loopback_only "$work/$name.b/dds.xml"
  same_csvs "$ra" "$work/$name.a" "$name, run a"
  same_csvs "$rb" "$work/$name.b" "$name, run b"
  echo "  $name: both runs done in $(elapsed "$t0") s"
}

together different "$work/case2-short.yaml" "$work/case2.ref" "$work/case1-short.yaml" "$work/case1.ref"
together same "$work/case2-short.yaml" "$work/case2.ref" "$work/case2-short.yaml" "$work/case2.ref"

echo "PASS: test_distributed_concurrent $mode ($(elapsed "$started") s)"
