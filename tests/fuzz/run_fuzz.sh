#!/bin/bash
# run_fuzz.sh build BUILD_DIR            configures and builds the fuzz targets with clang
# run_fuzz.sh run BUILD_DIR TARGET SECONDS
#   runs one target for SECONDS on a scratch copy of its seed corpus (tests/fuzz/corpus/NAME);
#   a crash, leak, sanitizer report or timeout fails, and the input is kept in BUILD_DIR.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
mode=$1 build=$2
case $mode in
  build)
    for tool in clang-14 clang++-14; do
      command -v "$tool" >/dev/null || { echo "FAIL: $tool missing (tools/install-deps.sh)"; exit 1; }
    done
    if [[ ! -f $build/CMakeCache.txt ]]; then
      launcher=()  # ccache, as in the main build, when it is there
      command -v ccache >/dev/null &&
        launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
      CC=clang-14 CXX=clang++-14 cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE= \
        "${launcher[@]}" >"$build.configure.log" 2>&1 ||
        { tail -n 20 "$build.configure.log"; exit 1; }
    fi
    cmake --build "$build" -j2 --target fuzz_agent_sample fuzz_scenario_loader >"$build.build.log" 2>&1 || { tail -n 30 "$build.build.log"; exit 1; }
    echo "fuzz targets built in $build"
    ;;
  run)
    target=$3 seconds=$4
    name=${target#fuzz_}
    seeds=$here/corpus/$name
    [[ -d $seeds ]] || { echo "FAIL: no seed corpus $seeds"; exit 1; }
    [[ -x $build/$target ]] || { echo "FAIL: $build/$target not built"; exit 1; }
    scratch=$(mktemp -d /tmp/consensus-fuzz.XXXXXX)
    trap 'rm -rf "$scratch"' EXIT
    mkdir "$scratch/corpus"
    status=0
    # -timeout: one input slower than 5 s is a hang; -rss_limit_mb: one over 1.5 GB a finding.
    "$build/$target" "$scratch/corpus" "$seeds" -max_total_time="$seconds" -timeout=5 \
      -rss_limit_mb=1536 -max_len=16384 -print_final_stats=1 \
      -artifact_prefix="$build/$target-" >"$scratch/log" 2>&1 || status=$?
    if ((status != 0)); then
      tail -n 40 "$scratch/log"
      echo "FAIL: $target found a problem (exit $status); input kept as $build/$target-*"
      exit 1
    fi
    grep -E "stat::number_of_executed_units|stat::new_units_added" "$scratch/log" | tr '\n' ' '
    echo
    echo "PASS: $target ran ${seconds} s from $(find "$seeds" -type f | wc -l) seeds, no finding"
    ;;
  *) echo "usage: run_fuzz.sh build|run BUILD_DIR [TARGET SECONDS]"; exit 2 ;;
esac
