# Example: a real-time run against the wall clock (docs/hardware.md, "Real-time mode").
# What it shows: paper case 2 as 1 kHz sampled-data control, each agent a periodic loop on the
# host's clock from one common start instant, without lockstep: a sample that is not there by
# its cycle's deadline is replaced by the newest earlier one and counted late. The 20 ms delays
# are far above the loopback latency (about 0.1 ms): a sample is late only when the machine
# stalls a process for 20 ms or more, and a run without a late sample gives the lockstep bits
# (consensus-sim's). It records which sample every robot used at every step (network.csv), so
# consensus-sim can replay this very network afterwards, late samples included.
# Run (from the repository root; an installed copy is in PREFIX/share/consensus/scenarios/):
# $ build/bin/consensus-launch launch/scenarios/realtime.yaml --out runs/realtime --realtime
#   (`--per-robot` adds a progress line per robot, `--pin-cpus` pins agent i to CPU i mod N;
#   `build/bin/consensus-check launch/scenarios/realtime.yaml --realtime` checks it beforehand)
# What to look at: the progress lines (deadline misses, worst jitter, late samples) and
# runs/realtime/summary.json, `realtime`: `cycles` (6 x 10001), `deadline_misses` (0.4 % on
# this shared 2-core VM), the period jitter and latency percentiles (p99 0.4 and 0.25 ms),
# `late_samples` per edge, and what the host granted (`robots[].realtime.host`: SCHED_FIFO
# where permitted). The wall time is the horizon (10 s) plus about a second of start-up.
# Replay the run's network: in a copy of this file next to runs/realtime, add under `graph:`
#   network: {trace: realtime}        # the run folder, relative to the copy
# and run it with consensus-sim: every robot's CSV equals the real-time run's, byte for byte
# (docs/networks.md, "Replay").
name: realtime
description: "Paper case 2 (T = 0.02 s) in real time: 1 kHz loops on the host clock, network recorded for replay"
time:                 # docs/scenario.md, `time`
  step: 0.001         # control period T [s]: each agent's loop runs at 1 kHz
  horizon: 10.0       # simulated seconds (case 2 reaches 1e-6 rad at about 7.3 s)
gravity: 0.0          # arms in a horizontal plane, as in the paper
controller:           # paper case 2's gains (docs/method.md; docs/scenario.md, `controller`)
  alpha: 2.0          # consensus gain of the reference velocity
  K: 15.0             # K_i = 15 I
  Gamma: 0.01         # adaptation gain Gamma_i = 0.01 I
  lambda1: 4.0        # sliding observer gains Lambda1, Lambda2
  lambda2: 200.0
retraction:           # keeps each estimate where its inertia matrix stays positive (docs/method.md)
  center: [1.0, 0.25, 0.15]
control:              # docs/scenario.md, `control`
  mode: sampled       # real time needs sampled control (consensus-check: realtime-needs-sampled)
hardware:             # docs/scenario.md, `hardware`
  backend: analytic   # the arm inside each agent, paced by the host clock (link: by the robot's)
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
  edges:              # "j -> i": robot i receives from robot j
    - "1 -> 2"
    - "2 -> 3"
    - "3 -> 4"
    - "4 -> 5"
    - "5 -> 6"
    - "6 -> 1"
    - "3 -> 1"
    - "5 -> 3"
    - "2 -> 6"
output:               # docs/scenario.md, `output`
  every: 10           # one CSV row per 10 steps
  checkpoints: [1, 2, 5, 10] # times [s] at which summary.json reports the spread
  convergence_tolerance: 1.0e-6  # spread [rad] below which the run counts as converged
  network_trace: true # write network.csv: the sample each robot used at each step (docs/networks.md)
