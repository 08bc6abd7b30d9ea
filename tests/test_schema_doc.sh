#!/usr/bin/env bash
# docs/scenario.md must contain the schema exactly as the loader defines it.
set -euo pipefail
sim="$1"; doc="$2"
expected="$("$sim" --schema)"
if ! grep -qF -- "$(printf '%s\n' "$expected" | sed -n '2,4p')" "$doc"; then
  echo "docs/scenario.md lacks the schema header"; exit 1
fi
actual="$(sed -n '/^## Reference$/,$p' "$doc" | tail -n +2)"
if [ "$actual" != "$expected" ]; then
  echo "docs/scenario.md is out of date; regenerate its reference with: consensus-sim --schema"
  diff <(printf '%s\n' "$expected") <(printf '%s\n' "$actual") || true
  exit 1
fi
echo "schema doc up to date"
