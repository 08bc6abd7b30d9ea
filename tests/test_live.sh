#!/usr/bin/env bash
# consensus-launch --live against the reference client @foxglove/ws-protocol
# (tests/js/live_check.mjs; docs/recording.md, "Live view"):
#   clients  two clients, one of them late: channels, subscriptions, messages that decode with
#            their schemas, stamped with the clock's time
#   stuck    a client that reads nothing for 10 s is told of drops, and the run is not slower
#            than the same run without a live view (A/B side by side)
set -euo pipefail
launch="$1"; root="$2"; js="$3"; mode="$4"
work="$(mktemp -d)"
launcher=""
# The launchers (the side-by-side plain run's too) by pid: those whose command line holds $work.
cleanup() {
  [ -n "$launcher" ] && kill "$launcher" 2>/dev/null
  for pid in $(pgrep -f -- "--out $work/" || true); do kill "$pid" 2>/dev/null; done
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; [ -f "$work/launch.log" ] && tail -n 20 "$work/launch.log"; exit 1; }
# long_run HORIZON: case 2 for HORIZON s (the paper's 20 s take about 1 s in lockstep here).
long_run() {
  sed -E -e "s/^  horizon: [0-9.]+/  horizon: $1/" "$root/launch/scenarios/paper-case2-T0.02.yaml" >"$work/s.yaml"
}
# live OUT: starts the launcher with --live on a free loopback port; sets $url.
live() {
  timeout 300 "$launch" "$work/s.yaml" --out "$work/$1" --live 127.0.0.1:0 >"$work/launch.log" 2>&1 &
  launcher=$!
  for _ in $(seq 200); do
    url=$(grep -o 'ws://127\.0\.0\.1:[0-9]*' "$work/launch.log" || true)
    [ -n "$url" ] && return 0
    kill -0 "$launcher" 2>/dev/null || fail "consensus-launch ended before serving the live view"
    sleep 0.1
  done
  fail "no live view address within 20 s"
}
finished() {
  local status=0
  wait "$launcher" || status=$?
  launcher=""
  [ "$status" -eq 0 ] || fail "consensus-launch exited with $status"
}
now() { date +%s%N; }
case "$mode" in
  clients)
    long_run 150
    live clients
    node "$js/live_check.mjs" "$url" clients || fail "live_check clients"
    finished
    [ -s "$work/clients/run.mcap" ] || fail "no run.mcap next to the live view"
    ;;
  stuck)
    # A/B in one sitting and under the same load: the run without a live view (A) and the run
    # with a client that reads nothing for 10 s (B) start together, so load from elsewhere slows
    # both. One after the other, B/A ranged from 0.71 to 2.58 on this shared machine (2 cores,
    # load 5 to 7); side by side from 0.73 to 1.10 (28 pairs, load 4 to 12), 0.97 on average.
    # Each run's time is its launcher's: the client, which stalls 10 s by design, is waited for
    # after.
    # B must outlast the client's stall, or no drop can be reported: a quiet machine runs 300 s
    # of case 2 in about 6 s, so the horizon is stretched until the runs take 15 s or more.
    horizon=300
    for _ in 1 2 3; do
      long_run "$horizon"
      rm -rf "$work/plain" "$work/stuck"
      start=$(now)
      ( timeout 300 "$launch" "$work/s.yaml" --out "$work/plain" >"$work/plain.log" 2>&1 &&
          echo $(( ($(now) - start) / 1000000 )) >"$work/plain.ms" ) &
      plain_pid=$!
      live stuck
      node "$js/live_check.mjs" "$url" stuck >"$work/client.log" 2>&1 &
      client=$!
      finished
      stuck=$(( ($(now) - start) / 1000000 ))
      client_status=0
      wait "$client" || client_status=$?
      wait "$plain_pid" || fail "plain run: $(tail -n 5 "$work/plain.log")"
      plain=$(cat "$work/plain.ms")
      [ "$stuck" -ge 15000 ] && break
      echo "runs of $horizon s took $plain ms and $stuck ms: too short to hold the stall, stretched"
      horizon=$(( horizon * 20000 / (plain + 1) + 1 ))
    done
    cat "$work/client.log"
    echo "side by side: run without live view: $plain ms; with a client stuck for 10 s: $stuck ms (load $(cut -d' ' -f1 /proc/loadavg))"
    [ "$stuck" -ge 15000 ] || fail "the run took $stuck ms: too short to hold a 10 s stall"
    [ "$client_status" -eq 0 ] || fail "live_check stuck"
    # Above the noise side by side (at most +10 %), below a run held up by a client that reads
    # nothing (10 s longer: +50 % for the 20 s the horizon aims at).
    [ "$stuck" -le $(( plain * 5 / 4 + 2000 )) ] || fail "the stuck client slowed the run"
    ;;
  *) echo "unknown mode $mode"; exit 2 ;;
esac
echo "PASS: test_live $mode"
