#!/usr/bin/env bash
# Bad sweep files are refused before any point runs, with file:line:column and the cause, and
# no sweep folder is made (docs/sweeps.md).
# Usage: test_sweep_errors.sh CONSENSUS_SWEEP
set -euo pipefail
sweep=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# refused 'YAML' 'expected message (grep -E)'
refused() {
  printf '%s\n' "$1" > "$work/bad.yaml"
  status=0
  "$sweep" "$work/bad.yaml" --out "$work/out" -q > /dev/null 2> "$work/err" || status=$?
  [ "$status" -eq 2 ] || fail "exit $status (expected 2) for: $1"
  [ ! -e "$work/out" ] || fail "made a sweep folder for: $1"
  grep -Eq "^consensus-sweep: $work/bad.yaml:$2" "$work/err" || fail "for: $1
  expected: $2
  got:      $(cat "$work/err")"
}
base='scenario: paper-case2-T0.02
axes:'
refused "$base
  graph.dealy: [0.02]" "3:3: graph.dealy: unknown key 'dealy' in \`graph\`"
refused "$base
  controler.alpha: [1.0]" "3:3: controler.alpha: unknown key 'controler'"
refused "$base
  controller.alpha: [1.0, fast]" "3:27: controller.alpha: expected a number \(schema: number > 0\), got 'fast'"
refused "$base
  robots[1].q0: [0.3]" "3:18: robots\[1\].q0: expected a list"
refused "$base
  controller.sign: [smooth, exakt]" "3:29: controller.sign: expected one of the choices \(schema: smooth \| exact\), got 'exakt'"
refused "$base
  retraction.enabled: [maybe]" "3:24: retraction.enabled: expected true or false"
refused "$base
  controller.alpha: []" "3:21: controller.alpha: empty axis"
refused "$base
  graph.delay: {range: [0.1, 0.02, 0.02]}" "3:24: graph.delay.range: empty axis"
refused "$base
  controller.alpha: {uniform: [1, 2], samples: 3}" "3:3: controller.alpha: a random axis needs a seed"
refused "$base
  controller.alpha: {normal: [2, 0.3]}
mode: random
samples: 4" "3:3: controller.alpha: a random axis needs a seed"
refused "$base
  graph.delay: [0.0155]" "3:17: graph.delay: graph.delay = 0.0155 does not fit the base scenario: .*whole number of steps"
refused "$base
  controller.alpha: [-1.0]" "3:22: controller.alpha: .*must be positive"
refused "$base
  robots[9].q0: [[0, 0]]" "3:3: robots\[9\].q0: the base scenario's robots has 6 items"
refused "$base
  robots[0].controller.alpha: [1.0]" "3:3: .*alpha is shared by all robots"
refused "$base
  graph.delay: [0.02]
  graph.delay: [0.1]" "4:3: graph.delay: axis given twice"
refused "scenario: no-such-scenario
axes:
  graph.delay: [0.02]" "1:11: scenario: no scenario file 'no-such-scenario'"
refused "$base
  graph.delay: [0.02]
metrics: [final_spread, speed]" "4:25: metrics: unknown metric 'speed'"
refused "$base
  graph.delay: [0.02]
mode: random" "4:7: samples: mode: random needs samples"
refused "$base
  graph.delay: [0.02]
sampels: 3" "4:1: sampels: unknown key"
refused "$base
  generate.seed: [1, 2]" "3:3: generate.seed: generate.\* axes need a generated base"
echo "PASS: 20 bad sweep files refused with line, column and cause"

# A file the machine cannot write is the sweep's fault, not the point's result: the sweep stops
# naming the file and its cause, and sweep.csv lists no row for the point (so that --resume runs
# it again). Case 1's robot CSVs (~480 kB) exceed a 64 kB file size limit; with SIGXFSZ ignored,
# write() fails with EFBIG.
printf 'scenario: paper-case1\naxes:\n  controller.alpha: [1.0]\n' >"$work/disk.yaml"
status=0
(
  trap '' XFSZ
  ulimit -f 64
  "$sweep" "$work/disk.yaml" --out "$work/disk" -q >/dev/null 2>"$work/err"
) || status=$?
[ "$status" -eq 1 ] || fail "a write failure: exit $status (expected 1): $(cat "$work/err")"
grep -Eq "^consensus-sweep: stopped: point 0: cannot write $work/disk/points/0\.partial-[^/]+/robot_[0-9]+\.csv: File too large" \
  "$work/err" || fail "the write failure is not named: $(cat "$work/err")"
rows=$(($(wc -l <"$work/disk/sweep.csv") - 1))
[ "$rows" -eq 0 ] || fail "sweep.csv records the point the disk refused: $(cat "$work/disk/sweep.csv")"
echo "PASS: a write failure stops the sweep, named, and records no point"
