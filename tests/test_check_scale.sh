#!/bin/bash
# Scale of the pre-flight check and the scenario generator (docs/scaling.md): 1000 robots, each step
# well under a generous 30 s (measured on 2 cores: make-scenario 0.7 s, consensus-check 0.3 s;
# they were 14.6 s and 7.6 s, O(N^3)). Strict figures belong to bench/. The report of so many
# robots leaves the Laplacian eigenvalues out and says so.
# Usage: test_check_scale.sh CONSENSUS_CHECK SOURCE_DIR
set -euo pipefail
check=$1
src=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

fail() {
  echo "FAIL: $*" >&2
  exit 1
}
now_ms() { date +%s%3N; }
limit_ms=30000

started=$(now_ms)
"$src/tools/make-scenario" --robots 1000 --seed 4 --out "$work/n1000.yaml"
generated=$(($(now_ms) - started))
((generated < limit_ms)) || fail "make-scenario --robots 1000 took $generated ms"

started=$(now_ms)
"$check" "$work/n1000.yaml" >"$work/report.txt" || fail "consensus-check failed: $(tail -n 5 "$work/report.txt")"
checked=$(($(now_ms) - started))
((checked < limit_ms)) || fail "consensus-check of 1000 robots took $checked ms"

grep -q "1000 robots, 1500 edges" "$work/report.txt" || fail "report header: $(head -n 1 "$work/report.txt")"
grep -qE "^  strongly connected +yes" "$work/report.txt" || fail "the ring is not strongly connected?"
grep -qE "^  Laplacian eigenvalues +not computed above 500 robots" "$work/report.txt" ||
  fail "the report does not say why the eigenvalues are missing"
grep -qE "^  Theorem 2 \(strongly connected\) +applies" "$work/report.txt" || fail "Theorem 2 does not apply?"
echo "PASS: test_check_scale (make-scenario $generated ms, consensus-check $checked ms, 1000 robots)"
