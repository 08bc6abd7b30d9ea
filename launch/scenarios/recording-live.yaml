# Example: what a run records, and watching it live (docs/recording.md).
# What it shows: paper case 1 (a directed spanning tree rooted at robot 5, no delays) run as a
# clock and six agent processes, with the live view on: consensus-launch serves the run over
# the Foxglove WebSocket protocol while it goes, and writes run.mcap (the same channels) next to
# the CSVs. Every run writes run.mcap unless `output.mcap: false`; consensus-sim writes it too,
# but only consensus-launch has a live view.
# Run (from the repository root; an installed copy is in PREFIX/share/consensus/scenarios/):
# $ build/bin/consensus-launch launch/scenarios/recording-live.yaml --out runs/recording-live --live 127.0.0.1:0
#   (`--live 127.0.0.1:0` takes a free port and prints it; `--live` alone serves
#   ws://127.0.0.1:8765, Foxglove's default. A lockstep run goes faster than real time, about
#   7x here: to watch at wall speed, run a sampled scenario with --realtime, as realtime.yaml)
# What to look at: the launcher's first line, "live view: ws://127.0.0.1:PORT (Foxglove
# WebSocket)": in Foxglove or Lichtblick, Open connection, Foxglove WebSocket, that address;
# a Plot panel of /consensus.spread (it falls to 5e-14 rad, converged at about 9.2 s) and of
# /robot_1/state.q[0] ... /robot_6/state.q[0] (all meet robot 5's initial 0.5 rad: the root is
# driven by no one); /edge/5_to_1 ... carry each edge's applied delay (0 here); the Log panel
# shows /log (start, ready, stop). Afterwards open
# runs/recording-live/run.mcap the same way (File, Open local file), or in PlotJuggler; the
# checkpoints below are marked in /consensus (`checkpoint: true`).
name: recording-live
description: "Paper case 1 recorded to run.mcap and served live over the Foxglove WebSocket protocol"
time:                 # docs/scenario.md, `time`
  step: 0.001         # integration step h [s]
  horizon: 20.0       # simulated seconds (case 1 reaches 1e-6 rad at about 9.2 s)
gravity: 0.0          # arms in a horizontal plane, as in the paper
controller:           # paper case 1's gains (docs/method.md; docs/scenario.md, `controller`)
  alpha: 3.0          # consensus gain of the reference velocity
  K: 8.0              # K_i = 8 I
  Gamma: 0.01         # adaptation gain Gamma_i = 0.01 I
  lambda1: 4.0        # sliding observer gains Lambda1, Lambda2
  lambda2: 200.0
retraction:           # keeps each estimate where its inertia matrix stays positive (docs/method.md)
  center: [1.0, 0.25, 0.15]
robots:               # paper case 1's six two-link arms, at rest (docs/scenario.md, `robots[]`)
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
graph:                # paper case 1: spanning tree, robot 5 the only root (docs/scenario.md, `graph`)
  weight: 1.0         # w_ij of every edge
  delay: 0.0          # T_ij [s]: no delays
  edges:              # "j -> i": robot i receives from robot j
    - "5 -> 1"
    - "5 -> 4"
    - "1 -> 2"
    - "6 -> 2"
    - "2 -> 3"
    - "4 -> 3"
    - "3 -> 6"
output:               # what a run writes (docs/scenario.md, `output`; docs/recording.md)
  every: 10           # one CSV row, and one /robot_<id>/state message, per 10 steps (10 ms)
  checkpoints: [1, 2, 5, 10, 20]  # times [s] at which summary.json reports the spread
  convergence_tolerance: 1.0e-6  # spread [rad] below which the run counts as converged
  mcap: true          # write run.mcap (the default; false: CSVs and JSON only)
  network_trace: false  # true: also network.csv, the sample each robot used at each step (docs/networks.md)
