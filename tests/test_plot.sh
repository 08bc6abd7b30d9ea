#!/bin/bash
# tools/consensus-plot on a 1 s run of paper-case1: every figure is written as a real PNG, and a
# folder that is not a run folder is refused with exit status 2 and a message.
# Usage: test_plot.sh CONSENSUS_SIM SOURCE_DIR
set -euo pipefail
sim=$1
src=$2
plot=$src/tools/consensus-plot
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

fail() {
  echo "FAIL: $*" >&2
  exit 1
}

# A short copy of paper-case1 (the checkpoints must lie inside the horizon).
sed -e 's/^  horizon: 20.0/  horizon: 1.0/' -e 's/^  checkpoints: .*/  checkpoints: [0.5, 1]/' \
  "$src/launch/scenarios/paper-case1.yaml" >"$work/short.yaml"
grep -q '^  horizon: 1.0' "$work/short.yaml" || fail "could not shorten the scenario"
"$sim" "$work/short.yaml" --out "$work/run" --quiet >/dev/null || fail "consensus-sim failed"

"$plot" "$work/run" >"$work/plot.out" || fail "consensus-plot failed"
for name in positions torques spread velocity_error parameters; do
  png=$work/run/figures/$name.png
  [[ -f $png ]] || fail "$name.png missing"
  [[ $(head -c 8 "$png" | od -An -tx1 | tr -d ' \n') == 89504e470d0a1a0a ]] ||
    fail "$name.png is not a PNG"
  size=$(stat -c %s "$png")
  ((size > 10000)) || fail "$name.png is only $size bytes"
  grep -qF "$png" "$work/plot.out" || fail "$name.png not reported"
done

# --out puts the figures elsewhere.
"$plot" "$work/run" --out "$work/figs" >/dev/null || fail "consensus-plot --out failed"
[[ -f $work/figs/spread.png ]] || fail "--out ignored"

# Not a run folder: an empty folder, then one with summary.json but no robot CSV.
expect_refusal() {
  local dir=$1 missing=$2 status=0
  "$plot" "$dir" >/dev/null 2>"$work/err" || status=$?
  ((status == 2)) || fail "$dir: exit status $status, expected 2"
  grep -q "is not a run folder" "$work/err" || fail "$dir: no clear message: $(cat "$work/err")"
  grep -qF "$missing" "$work/err" || fail "$dir: message does not name $missing"
  [[ ! -d $dir/figures ]] || fail "$dir: figures written for a non-run folder"
}
mkdir "$work/empty" "$work/summary-only"
expect_refusal "$work/empty" "summary.json"
expect_refusal "$work/empty" "robot_*.csv"
cp "$work/run/summary.json" "$work/summary-only/"
expect_refusal "$work/summary-only" "robot_*.csv"
echo "PASS"
