# Example: one run over two machines (docs/architecture.md, "Several machines").
# What it shows: robots 1-3 and the clock on host lab-a, robots 4-6 on lab-b; every process
# finds its peers at its hosts' unicast addresses (no multicast). The result is the same bits
# as on one machine (consensus-sim), whatever the layout.
# On two machines: put their addresses below, give both the same file and build, and run on
# each (the same --run-id on both, a new one for every run, e.g. $(date +%s)):
# $ build/bin/consensus-launch launch/scenarios/two-hosts.yaml --host lab-a --run-id 1001 --out runs/two-hosts
# $ build/bin/consensus-launch launch/scenarios/two-hosts.yaml --host lab-b --run-id 1001 --out runs/two-hosts
# A shared folder (NFS) as --out gives one complete run folder, with summary.json from lab-a;
# otherwise each host keeps its own robots' files. Or give lab-b
# `ssh: user@lab-b` and run only the first command, without --host and --run-id: it starts,
# watches and gathers lab-b over SSH (docs/architecture.md, "One command over SSH").
# On ONE machine, both hosts cannot share 127.0.0.1 (each host numbers its processes from 1,
# and two hosts at one address would bind the same ports). Two network namespaces joined by a
# veth pair stand in for the machines instead (as root; this is what the test suite does):
#   ip netns add lab-a; ip netns add lab-b
#   ip -n lab-a link add eth0 type veth peer name eth0 netns lab-b
#   ip -n lab-a addr add 10.213.7.1/24 dev eth0; ip -n lab-b addr add 10.213.7.2/24 dev eth0
#   for h in lab-a lab-b; do ip -n $h link set eth0 up; ip -n $h link set lo up; done
# then the two commands above, each prefixed by `ip netns exec lab-a` / `ip netns exec lab-b`
# (the second with & or in another terminal), and `ip netns del lab-a; ip netns del lab-b`.
# What to look at: each launcher's first line ("clock + 3 robot process(es) on lab-a", "3
# robot process(es) on lab-b"), dds-lab-a.xml (the peers at both addresses), and
# runs/two-hosts/summary.json: completed, robot CSVs identical to consensus-sim's.
name: two-hosts
description: "Paper case 2 (T = 0.02 s) over two hosts, three robots each"
hosts:                # docs/scenario.md, `hosts[]`; docs/architecture.md, "Several machines"
  - {name: lab-a, address: 10.213.7.1}   # name used by robots[].host and --host; unicast address for DDS
  - {name: lab-b, address: 10.213.7.2}   # add `ssh: user@host` to start it from lab-a over SSH
clock_host: lab-a     # the host that runs the clock master (default: the first)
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
    host: lab-a       # the host (hosts[].name) that runs this robot's agent
    links: [{mass: 1.0, length: 1.0}, {mass: 0.8, length: 0.8}]
    q0: [0.9, -0.5]
    ahat0: [1.0, 0.25, 0.15]
  - id: 2
    host: lab-a
    links: [{mass: 1.2, length: 0.9}, {mass: 1.0, length: 0.7}]
    q0: [-0.6, 0.9]
    ahat0: [1.0, 0.25, 0.15]
  - id: 3
    host: lab-a
    links: [{mass: 1.5, length: 1.1}, {mass: 0.9, length: 0.9}]
    q0: [0.3, 1.4]
    ahat0: [1.0, 0.25, 0.15]
  - id: 4
    host: lab-b
    links: [{mass: 0.9, length: 0.8}, {mass: 0.7, length: 0.6}]
    q0: [-1.0, -0.6]
    ahat0: [1.0, 0.25, 0.15]
  - id: 5
    host: lab-b
    links: [{mass: 1.3, length: 1.2}, {mass: 1.1, length: 1.0}]
    q0: [0.5, 0.8]
    ahat0: [1.0, 0.25, 0.15]
  - id: 6
    host: lab-b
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
