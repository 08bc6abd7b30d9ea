#!/usr/bin/env bash
# run.mcap of consensus-sim and of consensus-launch, read by @mcap/core (tests/js/mcap_check.mjs):
# valid (magic, CRCs, summary, chunk indexes), every robot's messages equal to its CSV, and the
# file cut at random offsets still read up to its last complete chunk. output.mcap: false
# writes none.
set -euo pipefail
sim="$1"; launch="$2"; root="$3"; js="$4"; mode="$5"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
check() { node "$js/mcap_check.mjs" "$@"; }
case "$mode" in
  sim)
    for case in paper-case1 paper-case2-T0.02; do
      "$sim" "$root/launch/scenarios/$case.yaml" --out "$work/$case" --quiet
      check "$work/$case" --cuts 8
    done
    # With a network model, each edge's channel says what the network did to the sample used
    # at each of the receiver's rows, as network.csv does.
    sed -e "s/^graph:.*/graph:\n  network: {jitter: {distribution: uniform, max: 0.01}, loss: {model: bernoulli, p: 0.2}}/" \
      -e "s/^output:.*/output:\n  network_trace: true/" -e '/checkpoints:/d' -e 's/horizon: 20.0/horizon: 2.0/' \
      "$root/launch/scenarios/paper-case2-T0.02.yaml" >"$work/network.yaml"
    "$sim" "$work/network.yaml" --out "$work/network" --quiet
    check "$work/network" --cuts 2 --step 0.001
    sed 's/^output:/output:\n  mcap: false/' "$root/launch/scenarios/paper-case2-T0.02.yaml" \
      | sed '/checkpoints:/d; s/^name: .*/name: no-mcap/; s/horizon: 20.0/horizon: 0.5/' >"$work/no-mcap.yaml"
    "$sim" "$work/no-mcap.yaml" --out "$work/no-mcap" --quiet
    if [ -e "$work/no-mcap/run.mcap" ]; then echo "output.mcap: false still wrote run.mcap"; exit 1; fi
    echo "output.mcap: false: no run.mcap"
    ;;
  distributed)
    timeout 300 "$launch" "$root/launch/scenarios/paper-case2-T0.02.yaml" --out "$work/launch"
    check "$work/launch" --cuts 4
    # The same values as the reference simulator's file, message for message.
    "$sim" "$root/launch/scenarios/paper-case2-T0.02.yaml" --out "$work/sim" --quiet
    for f in "$work"/sim/robot_*.csv; do cmp "$f" "$work/launch/$(basename "$f")"; done
    node "$js/mcap_compare.mjs" "$work/sim" "$work/launch" --min 2001
    # With a network model the agents write what their in-edges did at their CSV rows
    # (robot_<id>_edges.csv, or network.csv's parts with output.network_trace), the launcher
    # records it, and the /edge channels equal consensus-sim's message for message.
    sed -e "s/^graph:.*/graph:\n  network: {jitter: {distribution: uniform, max: 0.01}, loss: {model: bernoulli, p: 0.2}}/" \
      -e '/checkpoints:/d' -e 's/horizon: 20.0/horizon: 2.0/' \
      "$root/launch/scenarios/paper-case2-T0.02.yaml" >"$work/network.yaml"
    sed -e "s/^output:.*/output:\n  network_trace: true/" "$work/network.yaml" >"$work/network-trace.yaml"
    grep -q "^  network: {jitter" "$work/network.yaml" && grep -q "network_trace: true" "$work/network-trace.yaml"
    for net in network network-trace; do
      "$sim" "$work/$net.yaml" --out "$work/sim-$net" --quiet --ignore-check 2>/dev/null
      timeout 300 "$launch" "$work/$net.yaml" --out "$work/launch-$net" --ignore-check >/dev/null
      node "$js/mcap_compare.mjs" "$work/sim-$net" "$work/launch-$net" --min 201
      if compgen -G "$work/launch-$net/robot_*_edges.csv" >/dev/null; then
        echo "$net: robot_<id>_edges.csv left in the run folder"; exit 1
      fi
    done
    check "$work/launch-network-trace" --cuts 2 --step 0.001
    ;;
  realtime)
    # Case 2 as a 1 kHz sampled-data run against the wall clock, 2 s.
    sed -E -e 's/^  horizon: [0-9.]+/  horizon: 2.0/' -e 's/^  checkpoints: .*/  checkpoints: [1, 2]/' \
      -e 's/^gravity: ([0-9.]*).*/gravity: \1\ncontrol: {mode: sampled}\nhardware: {backend: analytic}/' \
      -e "s/^output:.*/output:\n  network_trace: true/" \
      "$root/launch/scenarios/paper-case2-T0.02.yaml" >"$work/rt.yaml"
    grep -q "network_trace: true" "$work/rt.yaml"
    timeout 300 "$launch" "$work/rt.yaml" --out "$work/rt" --realtime
    # Each edge says what the run's network did at its receiver's rows (the age of the sample
    # used, as network.csv has it), not the scenario's constant delay. (Where no sample was
    # late the two agree.)
    # And the one-way latency measured of that sample, as network.csv's latency_ns has it:
    # under 0.5 s on one host (the run's largest is milliseconds).
    check "$work/rt" --cuts 2 --log-clock wall --edges-at receiver --step 0.001 --latency 0.5
    # Without output.network_trace the agents write the same rows for the launcher only
    # (robot_<id>_edges.csv, removed by the summary).
    sed -e '/network_trace: true/d' "$work/rt.yaml" >"$work/rt-rows.yaml"
    if grep -q "network_trace" "$work/rt-rows.yaml"; then echo "could not drop network_trace"; exit 1; fi
    timeout 300 "$launch" "$work/rt-rows.yaml" --out "$work/rt-rows" --realtime >/dev/null
    check "$work/rt-rows" --log-clock wall --edges-at receiver --latency 0.5
    if compgen -G "$work/rt-rows/robot_*_edges.csv" >/dev/null; then
      echo "robot_<id>_edges.csv left in the real-time run folder"; exit 1
    fi
    ;;
  *) echo "unknown mode $mode"; exit 2 ;;
esac
