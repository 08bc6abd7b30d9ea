#!/bin/bash
# Installs the build into a temporary prefix and uses it as a user would: the installed
# consensus-sim runs a shipped scenario (shortened), a tiny consumer project builds against
# find_package(consensus) / consensus::method and runs, and cpack -G DEB yields a package that
# declares its dependencies and carries the programs.
# Usage: test_install.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$1
src=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

fail() {
  echo "FAIL: $*" >&2
  exit 1
}

prefix=$work/prefix
cmake --install "$build" --prefix "$prefix" >"$work/install.log" || {
  cat "$work/install.log" >&2
  fail "cmake --install failed"
}
for f in bin/consensus-sim bin/consensus-check bin/consensus-plot \
  share/consensus/scenarios/paper-case1.yaml \
  include/consensus/method/agent.hpp include/consensus/plant/planar_arm.hpp; do
  [[ -e $prefix/$f ]] || fail "$f not installed"
done
# Every shipped scenario and the files they name, as in the source tree; each loads where it is
# installed (a delay trace is found relative to its scenario) and passes the pre-flight check.
for f in "$src"/launch/scenarios/*; do
  installed=$prefix/share/consensus/scenarios/${f##*/}
  cmp -s "$f" "$installed" || fail "${f#"$src"/} is not installed as $installed"
  if [[ $f == *.yaml ]]; then
    "$prefix/bin/consensus-check" "$installed" >"$work/check.log" 2>&1 ||
      fail "the installed ${f##*/} does not pass consensus-check: $(tail -n 3 "$work/check.log")"
  fi
done
echo "installed: $(ls "$src"/launch/scenarios | wc -l) shipped scenario files, each loads"
config=$(find "$prefix" -name consensusConfig.cmake)
[[ -n $config ]] || fail "consensusConfig.cmake not installed"
echo "installed: $(find "$prefix" -type f | wc -l) files, package config ${config#"$prefix"/}"

# The installed simulator on the installed scenario, cut to 0.5 s (checkpoints inside horizon).
sed -e 's/^  horizon: 20.0/  horizon: 0.5/' -e 's/^  checkpoints: .*/  checkpoints: [0.5]/' \
  "$prefix/share/consensus/scenarios/paper-case1.yaml" >"$work/short.yaml"
grep -q '^  horizon: 0.5' "$work/short.yaml" || fail "could not shorten the scenario"
"$prefix/bin/consensus-sim" "$work/short.yaml" --out "$work/run" --quiet >/dev/null ||
  fail "installed consensus-sim failed"
[[ -f $work/run/summary.json ]] || fail "no summary.json from the installed consensus-sim"
echo "installed consensus-sim: run folder with $(ls "$work/run" | wc -l) entries"

# A consumer project outside the tree.
cmake -S "$src/tests/install_consumer" -B "$work/consumer" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix" >"$work/consumer.log" 2>&1 || {
  cat "$work/consumer.log" >&2
  fail "consumer configure failed"
}
cmake --build "$work/consumer" >>"$work/consumer.log" 2>&1 || {
  cat "$work/consumer.log" >&2
  fail "consumer build failed"
}
"$work/consumer/consumer" || fail "consumer failed"

# The Debian package (staged by CPack itself, nothing is installed on this machine).
command -v dpkg-deb >/dev/null || {
  echo "dpkg-deb missing: .deb check skipped"
  exit 0
}
(cd "$work" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$work/deb" >"$work/cpack.log" 2>&1) || {
  cat "$work/cpack.log" >&2
  fail "cpack -G DEB failed"
}
deb=$(ls "$work"/deb/consensus_*.deb)
info=$(dpkg-deb -I "$deb")
depends=$(sed -n 's/^ Depends: //p' <<<"$info")
[[ -n $depends ]] || fail "the .deb declares no Depends"
required=(libyaml-cpp libmujoco libeigen3-dev)
# A build with -DCONSENSUS_WITH_DDS=OFF has no DDS programs and needs no libddsc.
[[ -x $build/bin/consensus-agent ]] && required+=(libddsc0debian)
for pkg in "${required[@]}"; do
  grep -q "$pkg" <<<"$depends" || fail "Depends lacks $pkg: $depends"
done
contents=$(dpkg-deb -c "$deb")
for f in bin/consensus-sim share/consensus/scenarios/paper-case1.yaml cmake/consensus/consensusConfig.cmake; do
  grep -q "$f\$" <<<"$contents" || fail "$f not in $(basename "$deb")"
done
echo "$(basename "$deb"): Depends: $depends"
echo "PASS"
