# Example: the arms simulated by MuJoCo (docs/hardware.md, "backend").
# What it shows: paper case 2 (T = 0.02 s) at 1 kHz in sampled mode, each agent driving a MuJoCo
# model of its arm (built from the links below: hinge joints, motor actuators) instead of the
# project's own planar-arm model; physics at 0.5 ms, two MuJoCo steps per control period.
# Run (from the repository root; an installed copy is in PREFIX/share/consensus/scenarios/):
# $ build/bin/consensus-sim launch/scenarios/mujoco-plant.yaml --out runs/mujoco-plant
#   (or in processes: build/bin/consensus-launch launch/scenarios/mujoco-plant.yaml --out runs/mujoco-plant-dds)
# What to look at: summary.json's `convergence_time` (about 7.3 s) and `consensus_point`: the
# same as with `backend: analytic` to round-off (4e-16 rad), in other bits (another integrator
# of the same dynamics: docs/sampled-data.md, "Results"). MuJoCo costs time: about 3 s here
# against 0.3 s for the analytic arm.
name: mujoco-plant
description: "Paper case 2 (T = 0.02 s), 1 kHz sampled control of MuJoCo arms"
time:                 # docs/scenario.md, `time`
  step: 0.001         # control period T [s]: 1 kHz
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
  mode: sampled       # the agent reads q_k and writes tau_k, held over the period
hardware:             # docs/scenario.md, `hardware`; docs/hardware.md
  backend: mujoco     # MuJoCo in each agent process (analytic: the project's model; link: another process)
  physics_step: 0.0005  # largest MuJoCo step [s]: each 1 ms period is two steps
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
