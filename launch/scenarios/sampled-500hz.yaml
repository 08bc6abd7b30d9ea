# Example: sampled-data control at 500 Hz (docs/sampled-data.md).
# What it shows: paper case 2 (T = 0.02 s) with the controller as a sampled-data controller:
# every 2 ms each agent reads its arm's joint positions q_k, computes tau_k, and the arm holds
# tau_k for the whole period (zero-order hold); the observer and the estimates are integrated
# in two 1 ms RK4 sub-steps per period. 500 Hz is twice the rate at which case 2 leaves the
# observer's sliding patch (docs/sampled-data.md, "Does 1 kHz suffice?").
# Run (from the repository root; an installed copy is in PREFIX/share/consensus/scenarios/):
# $ build/bin/consensus-sim launch/scenarios/sampled-500hz.yaml --out runs/sampled-500hz
#   (or in processes: build/bin/consensus-launch launch/scenarios/sampled-500hz.yaml --out runs/sampled-500hz-dds)
# What to look at: the one-line summary and runs/sampled-500hz/summary.json: `convergence_time`
# (7.16 s, against 7.28 s for the continuous paper-case2-T0.02.yaml) and `consensus_point`,
# 0.9e-3 rad from the continuous run's (the sampling error); robot_<id>.csv has one row per 10
# periods (20 ms). The pre-flight check warns that the 2 ms hold meets robot 4's fastest mode
# (`hold-margin`, docs/sampled-data.md): at 250 Hz case 2 leaves the observer's patch.
name: sampled-500hz
description: "Paper case 2 (T = 0.02 s) as a 500 Hz sampled-data controller, observer in 1 ms sub-steps"
time:                 # docs/scenario.md, `time`
  step: 0.002         # control period T [s]: 500 Hz; delays must be whole periods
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
control:              # docs/scenario.md, `control`; docs/sampled-data.md
  mode: sampled       # read q_k, write tau_k held over the period (continuous: the RK4 reference)
  observer_substeps: 2  # RK4 sub-steps of observer and estimates per period (T / 2 = 1 ms each)
hardware:             # docs/scenario.md, `hardware`; docs/hardware.md
  backend: analytic   # the planar-arm model inside each agent process
  physics_step: 0.001 # the arm is integrated in whole steps of at most 1 ms (2 per period)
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
