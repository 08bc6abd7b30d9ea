# Wang & Meng 2015, simulation case 2: strongly connected graph, delays T = 1 s
# Numbers from the method reconstruction (docs/method.md §1.3, §2.2, §4, §5): [P] from the paper, [C] chosen
# there where the paper's text is silent. Robots are uniform rods (lc = l/2, I = m l^2/12).
name: paper-case2-T1
description: "Wang & Meng 2015, simulation case 2: strongly connected graph, delays T = 1 s"
time:
  step: 0.001      # h = 1 ms, 3.3x below the RK4 stability limit of case 2 (docs/method.md §6.4)
  horizon: 40.0
gravity: 0.0       # the paper's arms move in a horizontal plane
controller:
  alpha: 2.0         # [P]
  K: 15.0             # [P] K_i = 15.0 I
  Gamma: 0.01      # [P] Gamma_di = 0.01 I
  lambda1: 4.0     # [C]
  lambda2: 200.0   # [C]
  sign: smooth
  sign_slope: 200.0  # [P] a = 200
  update_law: s_bar
  eigen_floor: 0.005
retraction:        # docs/method.md §5.2, required for case 1
  enabled: true
  center: [1.0, 0.25, 0.15]
  lambda_lo: 0.015
  lambda_hi: 6.0
  bisection_iterations: 30
robots:            # main initial condition (docs/method.md §4.1): at rest, xhat(0) = q(0) (C1), vhat(0) = 0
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
graph:             # docs/method.md §2.2, case 2: strongly connected, unbalanced
  weight: 1.0
  delay: 1.0
  edges:           # "j -> i": robot i receives from robot j
    - "1 -> 2"
    - "2 -> 3"
    - "3 -> 4"
    - "4 -> 5"
    - "5 -> 6"
    - "6 -> 1"
    - "3 -> 1"
    - "5 -> 3"
    - "2 -> 6"
output:
  every: 10        # one CSV row per 10 ms
  checkpoints: [1, 2, 5, 10, 20, 40]
  convergence_tolerance: 1.0e-6
