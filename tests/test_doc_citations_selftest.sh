#!/usr/bin/env bash
# tests/check_doc_citations.sh can fail: a small clean tree passes, and the same tree with one
# citation that points nowhere (each kind the checker knows) fails, naming the file and line.
# Usage: test_doc_citations_selftest.sh CHECKER
set -uo pipefail
checker=${1:?usage: $0 CHECKER}
# The bad citations below are assembled from pieces so that this file itself cites nothing.
d="docs" name="S""PEC" iss="iss""ue" Iss="Iss""ue" hash="#" sect="§" dots=".."
work=$(mktemp -d "${TMPDIR:-/tmp}/doc-citations.XXXXXX") || exit 1
trap 'rm -rf -- "$work"' EXIT

make_clean_tree() {  # make_clean_tree DIR
  mkdir -p "$1/docs" "$1/src"
  cat >"$1/docs/method.md" <<'EOF'
# The method
## 1. Model
### 1.1 Dynamics
## 2. Graph
EOF
  cat >"$1/docs/other.md" <<'EOF'
# Other
## Some section
**A bold lead.** text. See [the dynamics](method.md#11-dynamics) and [below](#some-section).
Also [the method](method.md).
EOF
  cat >"$1/src/code.cpp" <<EOF
// The law (docs/method.md ${sect}1.1, ${sect}2); the rest in $d/other.md, "Some section", and
// $d/other.md, "A bold lead". A known problem elsewhere: ros2_control${hash}2529.
EOF
}

failures=0
clean=$work/clean
make_clean_tree "$clean"
if out=$(bash "$checker" "$clean" 2>&1); then
  echo "ok: a clean tree passes"
else
  echo "FAIL: the clean tree was refused:"; echo "$out"; failures=$((failures + 1))
fi

# case: FILE|LINE TEXT|what the message must contain
cases=(
  "src/a.cpp|// as in ${name} 7.1|names ${name}"
  "src/a.cpp|// the prototype of ${name}'s section 8|names ${name}"
  "src/a.sh|# see ${iss} 13 for why|issue number"
  "src/a.sh|# ${Iss} 11: trust|issue number"
  "$d/a.md|Fixed in ${hash}12.|issue number"
  "src/a.cpp|// $d/missing.md says why|$d/missing.md, which does not exist"
  "src/a.cpp|// $d/figures/none.png|$d/figures/none.png, which does not exist"
  "$d/a.md|See [that](missing.md).|links missing.md"
  "$d/a.md|See [that](other.md#no-such-anchor).|no heading with anchor #no-such-anchor"
  "$d/a.md|See [that](#nowhere).|no heading with anchor #nowhere"
  "src/a.cpp|// $d/other.md, \"No such section\"|no such heading or bold lead-in"
  "src/a.cpp|// docs/method.md ${sect}9.9|${sect}9.9, which docs/method.md does not have"
  "src/CMakeLists.txt|# the retraction (docs/method.md ${sect}1.2)|${sect}1.2, which docs/method.md does not have"
  "src/a.cpp|// text of ${dots}/shared/paper|points outside the repository"
)
for c in "${cases[@]}"; do
  IFS='|' read -r file text want <<<"$c"
  tree=$work/case
  rm -rf -- "$tree"
  make_clean_tree "$tree"
  mkdir -p "$tree/$(dirname "$file")"
  printf 'first line\n%s\n' "$text" >>"$tree/$file"
  lineno=$(wc -l <"$tree/$file")
  out=$(bash "$checker" "$tree" 2>&1)
  rc=$?
  if [[ $rc -eq 1 ]] && grep -qF -- "$file:$lineno: " <<<"$out" && grep -qF -- "$want" <<<"$out"; then
    echo "ok: refused $file:$lineno ($want)"
  else
    echo "FAIL: '$text' in $file: exit $rc, expected 1 with '$file:$lineno: ... $want'; got:"
    echo "$out"
    failures=$((failures + 1))
  fi
done

if ((failures > 0)); then
  echo "$failures self-test case(s) failed"
  exit 1
fi
echo "the citation check refuses every kind of citation that points nowhere"
