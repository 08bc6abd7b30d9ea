# Example: robots behind the hardware link (docs/hardware.md).
# What it shows: each agent drives its arm through the link (UDP on 127.0.0.1, every datagram
# MAC'd with a fresh key per robot and run) to a separate process that owns the arm, as a real
# arm's controller box would. With no `address`, consensus-launch starts one consensus-robot per
# robot as that stand-in: it runs MuJoCo, clamps the torques to 50 N m and reports positions
# from a 2^19-count encoder (quantised to 1.2e-5 rad), as a real joint does. Lockstep: the
# arm advances only when its agent's command arrives, so the run is deterministic.
# consensus-sim runs no link robot; this needs consensus-launch:
# Run (from the repository root; an installed copy is in PREFIX/share/consensus/scenarios/):
# $ build/bin/consensus-launch launch/scenarios/hardware-link.yaml --out runs/hardware-link
# What to look at: runs/hardware-link/summary.json: `link_warnings` is empty (no datagram was
# refused); each robot's `robot_side` holds the stand-in's counters (`accepted` = one command
# per step, `clamps` = torques it limited: robots 1, 4 and 6 in their first steps, `refused`
# empty); the q columns of robot_<id>.csv are what the encoders measured (multiples of the
# resolution), so the spread ends at one count (1.2e-5 rad), converged to the 1e-4 rad
# tolerance below at about 5.2 s; `retractions` counts the estimates pulled back into their
# feasible set, pushed there by the clamped torques the model does not know (none with a
# limit of 500 N m). About 4 s of wall time: each step is a UDP round trip per robot.
# A real arm instead: give the robot `hardware: {address: "IP:PORT", key_file: FILE}` and run
# a bridge that speaks the link protocol (docs/hardware.md, "Wiring a real robot").
name: hardware-link
description: "Paper case 2 (T = 0.02 s) at 1 kHz, each arm behind the link in a consensus-robot process"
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
  mode: sampled       # the link is a sampled-data interface: q_k in, tau_k out, once a period
hardware:             # every robot; docs/scenario.md, `hardware`; docs/hardware.md
  backend: link       # the arm lives in another process, reached over UDP
  physics: mujoco     # what consensus-robot simulates (analytic: the project's model)
  physics_step: 0.001 # its largest physics step [s]
  torque_limit: 50.0  # consensus-robot clamps |tau| per joint to this [N m] (a motor's limit)
  encoder_resolution: 1.2e-5  # measured q rounded to multiples of this [rad] (2 pi / 2^19)
  encoder_noise: 0.0  # std [rad] of Gaussian noise on measured q (seeded by noise_seed); 0 = none
  watchdog_periods: 20  # free run: the robot stops its arm after 20 periods without a command
  link_timeout: 5.0   # wall seconds after which an agent takes a silent robot for dead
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
  convergence_tolerance: 1.0e-4  # [rad]: the encoders resolve 1.2e-5 rad, so the spread cannot fall below that
