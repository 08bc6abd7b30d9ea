# Example: a secure run with DDS Security (docs/security.md).
# What it shows: the scenario itself asks for security, so a plain `consensus-launch` runs it
# authenticated and encrypted (as `--secure` would): the launcher makes a CA for this run, one
# identity per process and permissions that follow the graph (robot i may publish only on its
# out-edges' sample topics and read only its in-edges'), hands each process its folder, and
# removes every key after the run. A participant without a certificate of that CA reads
# nothing and injects nothing; the run never falls back to a plain one.
# consensus-sim is one process and has nothing to secure; this needs consensus-launch:
# Run (from the repository root; an installed copy is in PREFIX/share/consensus/scenarios/):
# $ build/bin/consensus-launch launch/scenarios/secure.yaml --out runs/secure
# What to look at: the launcher's first line says "clock + 6 robot process(es), secure"; the
# robot CSVs equal consensus-sim's of the same file byte for byte (security changes who may
# speak, not what is said); the run folder holds no key (docs/security.md, "Nothing secret in
# `ps` or in world-readable files"). The clock's "6 robots ready after" says about 1 s, against
# 0.2 s for the same run plain: the handshakes (docs/security.md, "Cost (measured)").
# Several hosts share one CA made once: `build/bin/consensus-security init SCENARIO --out DIR`,
# named by `security.dir` below (docs/security.md, "A lab's own CA (several hosts)").
name: secure
description: "Paper case 2 (T = 0.02 s), run with DDS Security: authenticated, encrypted, permissions from the graph"
time:                 # docs/scenario.md, `time`
  step: 0.001         # control period / integration step h [s]: 1 kHz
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
security:             # docs/scenario.md, `security`; docs/security.md
  enabled: true       # authenticated, encrypted run whose permissions follow the graph
  dir: ""             # "" = a new CA per run; a folder of consensus-security init for a lab's CA
