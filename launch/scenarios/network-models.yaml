# Example: networks as labs have them: jitter, loss, bursts, drift, a measured trace
# (docs/networks.md; the parameters are tc-netem's).
# What it shows: paper case 2 (T = 0.02 s) with a model on every edge: each sample gets extra
# delay on top of the edge's 20 ms, or is lost, drawn from seeded streams, so a lockstep run is
# exact and repeatable (same seed, same bits, in consensus-sim and in consensus-launch alike).
# The receiver uses the newest sample that has arrived (docs/method.md; docs/networks.md,
# "The receiver's rule"). Every edge has uniform jitter 0..10 ms; five add or replace one model:
#   1 -> 2  Bernoulli loss, 20 %               2 -> 3  Gilbert-Elliott bursts (17 %, mean burst 4)
#   3 -> 4  normal jitter, mean 10 ms           4 -> 5  a measured delay trace (network-delay-trace.csv)
#   5 -> 6  a periodic drift of 0..30 ms over 2 s
# Run (from the repository root; an installed copy is in PREFIX/share/consensus/scenarios/):
# $ build/bin/consensus-sim launch/scenarios/network-models.yaml --out runs/network-models
#   (the same bits in processes: build/bin/consensus-launch launch/scenarios/network-models.yaml --out runs/network-models-dds)
# What to look at: runs/network-models/summary.json, `edges`: per edge the samples, how many
# were `lost` (20 % on 1 -> 2; 14 % on 2 -> 3, in bursts of 3.5 on average, where the long
# run gives 1/6 and 1/r = 4; the trace's 50 on 4 -> 5; none elsewhere) and the age of the
# sample used (`delay_min`/`mean`/`max` [s]); network.csv, per step and edge, which sample was
# used and whether the one due was lost; run.mcap's /edge channels carry the same
# (docs/recording.md). The run still converges, at 7.15 s (7.28 s without the models:
# docs/networks.md, "Study"); `build/bin/consensus-check` names each edge's delay range and
# warns that loss and varying delays leave what the paper proves.
name: network-models
description: "Paper case 2 (T = 0.02 s) over modelled networks: jitter, Bernoulli and Gilbert-Elliott loss, drift, a delay trace"
time:                 # docs/scenario.md, `time`
  step: 0.001         # control period / integration step h [s]: 1 kHz
  horizon: 8.0        # simulated seconds; the trace covers steps 0..8000
gravity: 0.0          # arms in a horizontal plane, as in the paper
controller:           # paper case 2's gains (docs/method.md; docs/scenario.md, `controller`)
  alpha: 2.0          # consensus gain of the reference velocity
  K: 15.0             # K_i = 15 I
  Gamma: 0.01         # adaptation gain Gamma_i = 0.01 I
  lambda1: 4.0        # sliding observer gains Lambda1, Lambda2
  lambda2: 200.0
retraction:           # keeps each estimate where its inertia matrix stays positive (docs/method.md)
  center: [1.0, 0.25, 0.15]
robots:               # paper case 2's six two-link arms, at rest (docs/scenario.md, `robots[]`)
  # links from base to tip (mass [kg], length [m]; uniform rods), q0 the initial joint
  # positions [rad], ahat0 the initial estimate of the three parameters (the same for all)
  - id: 1
    links: [{mass: 1.0, length: 1.0}, {mass: 0.8, length: 0.8}]
    q0: [0.9, -0.5]
    ahat0: [1.0, 0.25, 0.15]
  - id: 2
    links: [{mass: 1.2, length: 0.9}, {mass: 1.0, length: 0.7}]
    q0: [-0.6, 0.9]
    ahat0: [1.0, 0.25, 0.15]
  - id: 3
    links: [{mass: 1.5, length: 1.1}, {mass: 0.9, length: 0.9}]
    q0: [0.3, 1.4]
    ahat0: [1.0, 0.25, 0.15]
  - id: 4
    links: [{mass: 0.9, length: 0.8}, {mass: 0.7, length: 0.6}]
    q0: [-1.0, -0.6]
    ahat0: [1.0, 0.25, 0.15]
  - id: 5
    links: [{mass: 1.3, length: 1.2}, {mass: 1.1, length: 1.0}]
    q0: [0.5, 0.8]
    ahat0: [1.0, 0.25, 0.15]
  - id: 6
    links: [{mass: 1.1, length: 1.0}, {mass: 0.6, length: 0.7}]
    q0: [-0.3, -1.1]
    ahat0: [1.0, 0.25, 0.15]
graph:                # paper case 2: strongly connected (docs/scenario.md, `graph`)
  weight: 1.0         # w_ij of every edge
  delay: 0.02         # T_ij [s] of every edge, a whole number of steps
  network_seed: 7     # seed of every edge's stream (same seed, same network)
  # Every edge's model (docs/scenario.md, `network`; docs/networks.md, "The models"):
  network:
    jitter: {distribution: uniform, max: 0.01}  # extra delay uniform in [0, 10 ms], rounded up to steps
  edges:              # "j -> i": robot i receives from robot j; a mapping can carry its own model
    # Bernoulli loss: each sample lost with probability p (netem `loss random`).
    - {from: 1, to: 2, network: {loss: {model: bernoulli, p: 0.2}}}
    # Gilbert-Elliott (netem `loss gemodel`): good -> bad with p, bad -> good with r; 1 - h
    # of the samples lost in bad (h = 0: all), 1 - k in good (k = 1: none).
    - {from: 2, to: 3, network: {loss: {model: gilbert_elliott, p: 0.05, r: 0.25, h: 0.0, k: 1.0}}}
    # Normal jitter replacing the uniform one: netem's mu (mean) and sigma (sd), truncated to [0, max].
    - {from: 3, to: 4, network: {jitter: {distribution: normal, max: 0.03, mean: 0.01, sd: 0.005}}}
    # A measured trace: extra delay [s] (or `lost`) of every sample; the path is relative to this file.
    - {from: 4, to: 5, network: {variation: {trace: network-delay-trace.csv}}}
    # A slow drift: extra delay A (1 - cos(2 pi t / P)) / 2, between 0 and A.
    - {from: 5, to: 6, network: {variation: {periodic: {amplitude: 0.03, period: 2.0}}}}
    - "6 -> 1"        # these four keep graph.network: the uniform jitter
    - "3 -> 1"
    - "5 -> 3"
    - "2 -> 6"
output:               # docs/scenario.md, `output`
  every: 10           # one CSV row per 10 steps
  checkpoints: [1, 2, 5, 8] # times [s] at which summary.json reports the spread
  convergence_tolerance: 1.0e-6  # spread [rad] below which the run counts as converged
  network_trace: true # write network.csv (docs/networks.md, "What a run records")
