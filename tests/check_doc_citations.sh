#!/usr/bin/env bash
# Words that point nowhere. Usage: check_doc_citations.sh SOURCE_DIR
# Scans every text file of the source tree (git's tracked and untracked-but-not-ignored files,
# or every file outside build*/ and .git/ when SOURCE_DIR is not a git checkout) and fails,
# naming file and line, when one
#   - mentions the method's reconstruction by its working name (an upper-case "S" "PEC" word: its
#     section numbers mean nothing here; docs/method.md is the project's own account),
#   - cites an issue by number (the word issue and a number, or a hash sign and a number; an
#     external tracker's reference such as ros2_control#<number> stays allowed),
#   - points at the shared folder outside the repository (the repository stands alone),
#   - cites a docs/<name>.md or .png file that does not exist, or links a doc or an anchor that
#     does not exist from a Markdown file,
#   - cites a section of docs/<name>.md by title (docs/<name>.md, "Title") that the doc has
#     neither as a heading nor as a bold lead-in,
#   - cites a section "§n" or "§n.m" that docs/method.md does not have (§ always means a
#     section of docs/method.md).
# Exit status 0 when nothing points nowhere, 1 otherwise, 2 on bad usage.
set -uo pipefail

root=${1:-}
[[ -n "$root" && -d "$root" ]] || { echo "usage: $0 SOURCE_DIR" >&2; exit 2; }
cd "$root" || exit 2

if git rev-parse --is-inside-work-tree >/dev/null 2>&1 &&
   [[ "$(git rev-parse --show-toplevel)" == "$(pwd -P)" ]]; then
  mapfile -t listed < <(git ls-files --cached --others --exclude-standard)
else
  mapfile -t listed < <(find . -path ./.git -prune -o -path './build*' -prune -o -type f -print |
                        sed 's|^\./||')
fi
existing=()
for f in "${listed[@]}"; do [[ -f "$f" ]] && existing+=("$f"); done
files=()
((${#existing[@]} > 0)) && mapfile -t files < <(grep -Il -- . "${existing[@]}")  # text files
if ((${#files[@]} == 0)); then
  echo "no text files under $root"
  exit 1
fi

failures=0
fail() {  # fail FILE:LINE MESSAGE
  echo "$1: $2"
  failures=$((failures + 1))
}

# Every match of a Perl regex as "file:line:match", one per line.
matches() { grep -HnoP -- "$1" "${files[@]}" 2>/dev/null; }

# 1. The reconstruction's working name, and issue numbers.
name="S""PEC"
while IFS= read -r hit; do
  fail "${hit%:*}" "names ${hit##*:} (cite docs/method.md's sections instead)"
done < <(matches "\\b${name}\\b")
while IFS= read -r hit; do
  fail "${hit%:*}" "cites an issue number: '${hit##*:}' (say what is meant, or cite a doc)"
done < <(matches '(?i)\bissues?\s+#?[0-9]+\b|(?<![\w&/#])#[0-9]+\b(?![\w-])')
while IFS= read -r hit; do
  fail "${hit%:*}" "points outside the repository: '${hit##*:}'"
done < <(matches '\.\./shared\b|/work''/shared\b')

# 2. docs/... files that do not exist (a path inside another repository, a/docs/x.md, is not ours).
while IFS= read -r hit; do
  path=${hit##*:}
  [[ -f "$path" ]] || fail "${hit%:*}" "cites $path, which does not exist"
done < <(matches '(?<![\w./-])docs/[\w./-]+\.(md|png)\b')

# GitHub's anchor of a heading: lower case, punctuation removed, spaces to hyphens.
slug() { tr '[:upper:]' '[:lower:]' | sed -e 's/[^[:alnum:] _-]//g' -e 's/ /-/g'; }
anchors_of() {  # anchors_of FILE: one anchor per line
  grep -E '^#{1,6} ' "$1" | sed -E 's/^#+ +//; s/ +#*$//' | slug
}

# Relative links of Markdown files: [text](path), [text](path#anchor), [text](#anchor).
for f in "${files[@]}"; do
  [[ "$f" == *.md ]] || continue
  dir=$(dirname "$f")
  while IFS= read -r hit; do
    line=${hit%%:*}
    target=${hit#*:}
    target=${target#](}
    target=${target%)}
    case "$target" in http://* | https://* | mailto:*) continue ;; esac
    file=${target%%#*}
    anchor=""
    [[ "$target" == *"#"* ]] && anchor=${target#*#}
    if [[ -z "$file" ]]; then
      file=$f
    else
      file=$dir/$file
      if [[ ! -e "$file" ]]; then
        fail "$f:$line" "links $target, which does not exist"
        continue
      fi
    fi
    if [[ -n "$anchor" && -f "$file" ]] && ! anchors_of "$file" | grep -qxF -- "$anchor"; then
      fail "$f:$line" "links $target: $file has no heading with anchor #$anchor"
    fi
  done < <(grep -noP '\]\([^)\s]+\)' "$f")
done

# 3. Sections cited by title: docs/<name>.md, "Title" (or without the comma).
while IFS= read -r hit; do
  where=${hit%%:docs/*}
  cite=${hit#"$where":}
  doc=${cite%%.md*}.md
  title=${cite#*\"}
  title=${title%\"}
  [[ -f "$doc" ]] || continue  # reported above
  if ! grep -E '^#{1,6} ' "$doc" | sed -E 's/^#+ +//' | grep -qiF -- "$title" &&
     ! grep -qF -- "**$title" "$doc"; then
    fail "$where" "cites $doc, \"$title\": no such heading or bold lead-in there"
  fi
done < <(matches '(?<![\w./-])docs/[\w-]+\.md,?\s+"[^"]+"')

# 4. Sections of docs/method.md: "## 6. Title" is §6, "### 6.3 Title" is §6.3.
if [[ -f docs/method.md ]]; then
  sections=$(grep -E '^#{2,4} [0-9]+(\.[0-9]+)*\.? ' docs/method.md |
             sed -E 's/^#+ ([0-9]+(\.[0-9]+)*)\.? .*/\1/')
  while IFS= read -r hit; do
    number=${hit##*§}
    grep -qxF -- "$number" <<<"$sections" ||
      fail "${hit%:*}" "cites §$number, which docs/method.md does not have"
  done < <(matches '§[0-9]+(\.[0-9]+)*')
else
  while IFS= read -r hit; do
    fail "${hit%:*}" "cites ${hit##*:}, but there is no docs/method.md"
  done < <(matches '§[0-9]+(\.[0-9]+)*')
fi

if ((failures > 0)); then
  echo "$failures citation(s) point nowhere"
  exit 1
fi
echo "every citation points somewhere (${#files[@]} files)"
