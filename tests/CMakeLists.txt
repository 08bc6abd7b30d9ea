include(GoogleTest)

# One test file per algorithm (Pinocchio style); each is its own executable so a crash in one
# does not hide the others. Each links only the library of the layer it tests (and what that
# library links), so a test that reaches above its layer does not build.
function(consensus_test name library)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${library} GTest::gtest_main ${ARGN})
  target_compile_definitions(${name} PRIVATE
    CONSENSUS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CONSENSUS_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

# The one exception base: kinds, their exit statuses, the context said once.
consensus_test(test_error consensus_error)
consensus_test(test_net consensus_net)
consensus_test(test_planar_arm consensus_plant)
# The fixed-size kernels of two-joint arms against the general ones, bit for bit.
consensus_test(test_sized_kernels consensus_method)
# The two-joint kernels over lanes (two robots per register) against the general kernels.
consensus_test(test_two_joint_lanes consensus_plant)
# Two agents stepped as a pair against each stepped alone (records, figures, failures).
consensus_test(test_agent_pair consensus_scenario)
consensus_test(test_mujoco_crosscheck consensus_plant mujoco::mujoco)
consensus_test(test_sampled_arm consensus_plant mujoco::mujoco)
consensus_test(test_sampled_agent consensus_sim)
consensus_test(test_graph consensus_method)
consensus_test(test_delay_queue consensus_method)
consensus_test(test_network_model consensus_method)
consensus_test(test_network_scenario consensus_sim nlohmann_json::nlohmann_json)
# The recording library: its thread writes the bytes a direct recorder writes; its reader.
consensus_test(test_recording consensus_recording nlohmann_json::nlohmann_json)
consensus_test(test_controller consensus_scenario)
consensus_test(test_observer consensus_method)
consensus_test(test_scenario consensus_scenario)
consensus_test(test_simulator consensus_sim)
# --out: the refusal decision, the facts of real paths, RunFolder's private staging folder.
consensus_test(test_run_target consensus_run)
add_dependencies(test_simulator consensus-sim)  # it runs the built consensus-sim
# The link backend's packets, sequence counters and loopback UDP endpoint (127.0.0.1 only).
consensus_test(test_link_protocol consensus_plant)
# The real-time loops' timing pieces (deadlines, loop figures, host settings).
consensus_test(test_realtime consensus_realtime)
# LinkRobot against a spawned consensus-robot (lockstep bit-exactness, garbage, watchdog, timeouts).
consensus_test(test_link_robot consensus_scenario nlohmann_json::nlohmann_json)
add_dependencies(test_link_robot consensus-robot)

# Each library includes only libraries below it (docs/architecture.md, "Layers"); the self-test
# plants bad includes in a temporary tree and requires each to be named by file:line.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME include_direction
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/include_direction.py ${PROJECT_SOURCE_DIR})
add_test(NAME include_direction_self_test
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/include_direction.py --self-test)

# docs/scenario.md is generated from the loader's schema table; fail when it drifts.
add_test(NAME scenario_schema_doc
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_schema_doc.sh $<TARGET_FILE:consensus-sim>
          ${PROJECT_SOURCE_DIR}/docs/scenario.md)

# DDS layer (idl/dds): loopback-only domains generated per test, every wait bounded.
if(CONSENSUS_WITH_DDS)
  find_package(Threads REQUIRED)
  add_executable(test_dds_layer test_dds_layer.cpp)
  target_link_libraries(test_dds_layer PRIVATE consensus_dds GTest::gtest_main Threads::Threads)
  target_compile_definitions(test_dds_layer PRIVATE CONSENSUS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(test_dds_layer DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endif()

# Pre-flight check (consensus-check) and the figures of a run (tools/consensus-plot).
consensus_test(test_preflight consensus_scenario)
add_test(NAME plot_figures
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_plot.sh $<TARGET_FILE:consensus-sim> ${PROJECT_SOURCE_DIR})
set_tests_properties(plot_figures PROPERTIES TIMEOUT 120)
add_test(NAME check_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_check_cli.sh $<TARGET_FILE:consensus-check>
          $<TARGET_FILE:consensus-sim> ${PROJECT_SOURCE_DIR})
set_tests_properties(check_cli PROPERTIES TIMEOUT 120)
add_test(NAME check_scale
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_check_scale.sh $<TARGET_FILE:consensus-check>
          ${PROJECT_SOURCE_DIR})
set_tests_properties(check_scale PROPERTIES TIMEOUT 120)

# The distributed runtime end to end (test_distributed_*.sh, helpers in distributed_common.sh):
# real consensus-clock and consensus-agent processes, started by consensus-launch or by hand,
# on loopback or in network namespaces the test creates itself, compared byte for byte with
# consensus-sim. Every process runs under `timeout`. One resource lock serialises them: they
# measure latencies (kill detection) and would otherwise compete for this 2-core machine.
if(CONSENSUS_WITH_DDS)
  set(consensus_distributed_args
    $<TARGET_FILE:consensus-sim> $<TARGET_FILE:consensus-launch>
    $<TARGET_FILE:consensus-clock> $<TARGET_FILE:consensus-agent> ${PROJECT_SOURCE_DIR})
  add_test(NAME distributed_paper
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_paper.sh ${consensus_distributed_args})
  add_test(NAME distributed_sampled
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_sampled.sh ${consensus_distributed_args})
  add_test(NAME distributed_link
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_link.sh ${consensus_distributed_args})
  set_tests_properties(distributed_link PROPERTIES TIMEOUT 300 RESOURCE_LOCK consensus_distributed_runs)
  # Attacks on the link (a hijacker of another user before the run; captured commands replayed
  # and forged mid-run), each in a network namespace of its own (root only, else skipped with
  # 77): nothing moves an arm, each is named.
  foreach(mode hijack replay)
    add_test(NAME distributed_link_${mode}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_link_attack.sh
              ${consensus_distributed_args} ${mode})
    set_tests_properties(distributed_link_${mode} PROPERTIES TIMEOUT 200 SKIP_RETURN_CODE 77
      RESOURCE_LOCK consensus_distributed_runs)
  endforeach()
  add_test(NAME distributed_twelve
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_twelve.sh ${consensus_distributed_args})
  add_test(NAME distributed_scale
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_scale.sh ${consensus_distributed_args})
  add_test(NAME distributed_discovery_trace
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_discovery_trace.sh ${consensus_distributed_args})
  add_test(NAME distributed_kill
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_kill.sh ${consensus_distributed_args})
  add_test(NAME distributed_concurrent
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_concurrent.sh ${consensus_distributed_args})
  # Two concurrent runs whose run ids map to one DDS domain.
  add_test(NAME distributed_concurrent_same_domain
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_concurrent.sh ${consensus_distributed_args}
            same-domain)
  consensus_test(test_runtime consensus_session consensus_dds)
  # The agent's stepping (lockstep) and pacing (real time) over a fake transport: no process,
  # no DDS (fake_transport.hpp); the reference simulator gives the expected bits.
  consensus_test(test_sample_stream consensus_process)
  consensus_test(test_stepper consensus_process consensus_sim)
  consensus_test(test_pacer consensus_process consensus_sim nlohmann_json::nlohmann_json)
  # The clock master's supervision over a fake transport: no process, no DDS.
  consensus_test(test_clock_supervisor consensus_clock)
  # The launcher's clock-offset rules for real time over several hosts.
  consensus_test(test_clock_offsets consensus_launcher)
  # The launcher's plan and supervision rules over a fake process table, without processes.
  consensus_test(test_launch_supervision consensus_launcher)
  consensus_test(test_sample_batches consensus_run)
  add_test(NAME distributed_interrupt
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_interrupt.sh ${consensus_distributed_args})
  set_tests_properties(distributed_interrupt PROPERTIES TIMEOUT 120
    RESOURCE_LOCK consensus_distributed_runs)
  # A hostile local program joins a run and replays the attacks that docs/architecture.md,
  # "Trust on the wire", guards against; it uses the DDS layer only, like the processes it attacks.
  add_executable(consensus-intruder intruder.cpp)
  target_link_libraries(consensus-intruder PRIVATE consensus_session consensus_dds)
  add_test(NAME distributed_intruder
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_intruder.sh ${consensus_distributed_args}
            $<TARGET_FILE:consensus-intruder>)
  set_tests_properties(distributed_intruder PROPERTIES TIMEOUT 300
    RESOURCE_LOCK consensus_distributed_runs)
  # Secure runs (docs/security.md): byte-identical paper runs with DDS Security, intruders without a
  # valid identity or permission read and inject nothing, and missing material fails closed.
  add_test(NAME distributed_secure
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_secure.sh ${consensus_distributed_args}
            $<TARGET_FILE:consensus-intruder> $<TARGET_FILE:consensus-security>)
  set_tests_properties(distributed_secure PROPERTIES TIMEOUT 300
    RESOURCE_LOCK consensus_distributed_runs)
  # Run folders, --overwrite and --out, lock and key hygiene, the exit-code table; the attacks
  # of other local users are played by throw-away uids (root only, else skipped and said).
  add_test(NAME run_folders
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_run_folders.sh $<TARGET_FILE:consensus-sim>
            $<TARGET_FILE:consensus-launch> $<TARGET_FILE:consensus-check>
            $<TARGET_FILE:consensus-security> ${PROJECT_SOURCE_DIR})
  set_tests_properties(run_folders PROPERTIES TIMEOUT 300 RESOURCE_LOCK consensus_distributed_runs)
  add_test(NAME distributed_missing
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_missing.sh ${consensus_distributed_args})
  # Writer histories of 1 kB: nearly every sample write finds its edge's history full and is
  # retried after the acks; results byte-identical, batches per edge kept.
  add_test(NAME distributed_backpressure
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_backpressure.sh ${consensus_distributed_args})
  # Faults that must lose nothing and be named right: a file-size limit, a full
  # tmpfs (root only, else skipped with 77), the launcher, the clock or a robot killed/frozen,
  # a --timeout beyond steady_clock's range.
  foreach(mode disk tmpfs orphans clock timeout frozen spawn clash)
    add_test(NAME distributed_faults_${mode}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_faults.sh ${consensus_distributed_args}
              ${mode})
    set_tests_properties(distributed_faults_${mode} PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77
      RESOURCE_LOCK consensus_distributed_runs)
  endforeach()
  # Network models (docs/networks.md): jitter, variation and loss give consensus-sim's bits in
  # consensus-launch; a real-time run's network.csv replays it in consensus-sim byte for byte.
  foreach(mode identity replay replay_mujoco)
    add_test(NAME distributed_network_${mode}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_network.sh
              ${consensus_distributed_args} ${mode})
    set_tests_properties(distributed_network_${mode} PROPERTIES TIMEOUT 300
      RESOURCE_LOCK consensus_distributed_runs)
  endforeach()
  # Real-time mode (docs/hardware.md, "Real-time mode"): byte identity with lockstep when no sample is late, a zero-delay
  # edge warned about and counted, a killed or frozen robot or a killed agent named.
  foreach(mode identity zerodelay unprivileged robotkill robotfreeze agentkill)
    add_test(NAME distributed_realtime_${mode}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_realtime.sh
              ${consensus_distributed_args} ${mode})
    set_tests_properties(distributed_realtime_${mode} PROPERTIES TIMEOUT 200
      SKIP_RETURN_CODE 77 RESOURCE_LOCK consensus_distributed_runs)
  endforeach()
  # Every scenario of launch/scenarios/ (by glob), run as its header says, checked for what it
  # claims (the two-hosts run needs root and ip netns, else only that run is skipped).
  add_test(NAME shipped_scenarios
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_examples.sh ${consensus_distributed_args})
  set_tests_properties(shipped_scenarios PROPERTIES TIMEOUT 300 LABELS "examples;distributed"
    RESOURCE_LOCK consensus_distributed_runs)
  # Needs root and ip netns (skipped with 77 otherwise); removes its namespaces on every exit.
  add_test(NAME distributed_multihost
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_multihost.sh ${consensus_distributed_args})
  set_tests_properties(distributed_paper PROPERTIES TIMEOUT 300)
  set_tests_properties(distributed_sampled PROPERTIES TIMEOUT 300)
  set_tests_properties(distributed_twelve PROPERTIES TIMEOUT 200)
  set_tests_properties(distributed_kill PROPERTIES TIMEOUT 200)
  set_tests_properties(distributed_scale PROPERTIES TIMEOUT 300)
  set_tests_properties(distributed_concurrent distributed_concurrent_same_domain
    PROPERTIES TIMEOUT 300)
  set_tests_properties(distributed_missing PROPERTIES TIMEOUT 120)
  set_tests_properties(distributed_backpressure PROPERTIES TIMEOUT 200)
  set_tests_properties(distributed_multihost PROPERTIES TIMEOUT 200 SKIP_RETURN_CODE 77)
  # One command over hosts reached by real SSH (sshd in namespaces; root, ip netns and
  # openssh-server needed, skipped with 77 otherwise): the 24-robot run and the faults.
  add_test(NAME distributed_ssh
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_ssh.sh ${consensus_distributed_args}
      ${PROJECT_BINARY_DIR}/js)
  add_test(NAME distributed_ssh_faults
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_ssh_faults.sh
      ${consensus_distributed_args})
  set_tests_properties(distributed_ssh distributed_ssh_faults PROPERTIES TIMEOUT 400
    SKIP_RETURN_CODE 77 RESOURCE_LOCK consensus_distributed_runs)
  set_tests_properties(distributed_ssh PROPERTIES FIXTURES_REQUIRED consensus_js)
  # Over the same SSH hosts: a secure run (each host only its own keys, none in ps), --realtime
  # with measured clock offsets (hosts whose CLOCK_MONOTONIC a time namespace shifts by -300 s
  # and +1000 s run; an offset known too roughly for the delays is refused), and the
  # pre-flight's changed-scenario and free-disk refusals.
  foreach(mode secure realtime preflight)
    add_test(NAME distributed_ssh_${mode}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_distributed_ssh_cases.sh
        ${consensus_distributed_args} ${mode} $<TARGET_FILE:consensus-intruder>
        $<TARGET_FILE:consensus-security> ${PROJECT_BINARY_DIR}/js)
    set_tests_properties(distributed_ssh_${mode} PROPERTIES TIMEOUT 400 SKIP_RETURN_CODE 77
      RESOURCE_LOCK consensus_distributed_runs)
  endforeach()
  set_tests_properties(distributed_ssh_realtime PROPERTIES FIXTURES_REQUIRED consensus_js)
  set_tests_properties(distributed_paper distributed_sampled distributed_twelve distributed_kill
    distributed_concurrent distributed_concurrent_same_domain distributed_missing
    distributed_backpressure
    distributed_multihost distributed_scale distributed_discovery_trace
    PROPERTIES RESOURCE_LOCK consensus_distributed_runs)
  set_tests_properties(distributed_discovery_trace PROPERTIES TIMEOUT 200)
endif()

# Fuzzing: libFuzzer targets for the sample decoder and the scenario loader, in a
# separate clang build (tests/fuzz/CMakeLists.txt), each run for a bounded time from the seed
# corpus in tests/fuzz/corpus. CONSENSUS_FUZZ_SECONDS sets the time per target.
set(CONSENSUS_FUZZ_SECONDS 45 CACHE STRING "Seconds each fuzz target runs in ctest")
if(CONSENSUS_WITH_DDS)
  set(consensus_fuzz_build ${PROJECT_BINARY_DIR}/fuzz)
  add_test(NAME fuzz_build
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzz.sh build ${consensus_fuzz_build})
  set_tests_properties(fuzz_build PROPERTIES TIMEOUT 900 FIXTURES_SETUP consensus_fuzz)
  foreach(target fuzz_agent_sample fuzz_scenario_loader)
    add_test(NAME ${target}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzz.sh run ${consensus_fuzz_build}
              ${target} ${CONSENSUS_FUZZ_SECONDS})
    set_tests_properties(${target} PROPERTIES TIMEOUT 300 FIXTURES_REQUIRED consensus_fuzz)
  endforeach()
endif()

# run.mcap (docs/recording.md) against the reference readers from npm: tests/js pins them in its
# package-lock.json, and the fixture installs them into the build tree with `npm ci`.
set(consensus_js ${PROJECT_BINARY_DIR}/js)
add_test(NAME js_reference_readers
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/js/setup.sh ${CMAKE_CURRENT_SOURCE_DIR}/js ${consensus_js})
set_tests_properties(js_reference_readers PROPERTIES TIMEOUT 300 FIXTURES_SETUP consensus_js)
add_test(NAME recording_sim
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_recording.sh $<TARGET_FILE:consensus-sim> none
          ${PROJECT_SOURCE_DIR} ${consensus_js} sim)
set_tests_properties(recording_sim PROPERTIES TIMEOUT 300 FIXTURES_REQUIRED consensus_js)
if(CONSENSUS_WITH_DDS)
  add_test(NAME recording_distributed
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_recording.sh $<TARGET_FILE:consensus-sim>
            $<TARGET_FILE:consensus-launch> ${PROJECT_SOURCE_DIR} ${consensus_js} distributed)
  add_test(NAME recording_realtime
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_recording.sh $<TARGET_FILE:consensus-sim>
            $<TARGET_FILE:consensus-launch> ${PROJECT_SOURCE_DIR} ${consensus_js} realtime)
  # consensus-launch --live against @foxglove/ws-protocol's client (tests/js/live_check.mjs).
  foreach(mode clients stuck)
    add_test(NAME live_view_${mode}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_live.sh $<TARGET_FILE:consensus-launch>
              ${PROJECT_SOURCE_DIR} ${consensus_js} ${mode})
  endforeach()
  # A distributed run killed mid-way: an agent, or the launcher itself (test_recording_kill.sh).
  foreach(mode agent launcher)
    add_test(NAME recording_kill_${mode}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_recording_kill.sh ${consensus_distributed_args}
              ${consensus_js} ${mode})
  endforeach()
  set_tests_properties(recording_distributed recording_realtime live_view_clients live_view_stuck
    recording_kill_agent recording_kill_launcher
    PROPERTIES TIMEOUT 400 FIXTURES_REQUIRED consensus_js RESOURCE_LOCK consensus_distributed_runs)
endif()

# Install into a temporary prefix, run the installed consensus-sim, build a find_package consumer
# (tests/install_consumer) against it, and check the cpack -G DEB package.
add_test(NAME install_package
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(install_package PROPERTIES TIMEOUT 300)

# The sweep file loader: ranges, random draws, point order, key paths, errors.
consensus_test(test_sweep_file consensus_sweep)

# consensus-sweep (docs/sweeps.md): a 4 x 3 grid of case 2 equal to consensus-sim point by point,
# kill and --resume, Ctrl-C, failing points as rows, pandas; bad sweep files refused by line.
add_test(NAME sweep_acceptance
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_sweep.sh $<TARGET_FILE:consensus-sweep>
          $<TARGET_FILE:consensus-sim> ${PROJECT_SOURCE_DIR})
set_tests_properties(sweep_acceptance PROPERTIES TIMEOUT 600)
add_test(NAME sweep_bad_files
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_sweep_errors.sh $<TARGET_FILE:consensus-sweep>)
set_tests_properties(sweep_bad_files PROPERTIES TIMEOUT 120)
# docs/sweeps.md ends with the sweep file's schema as consensus-sweep --schema prints it.
add_test(NAME sweep_schema_doc
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_schema_doc.sh $<TARGET_FILE:consensus-sweep>
          ${PROJECT_SOURCE_DIR}/docs/sweeps.md)
# consensus-sweep --slurm against a one-node Slurm cluster (munged, slurmctld, slurmd) that the
# test runs in a network namespace of its own; the job array's table equals the local one.
add_test(NAME sweep_slurm
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_sweep_slurm.sh $<TARGET_FILE:consensus-sweep>)
set_tests_properties(sweep_slurm PROPERTIES TIMEOUT 600)

# Words that point nowhere: no file of the repository names the method's reconstruction or an
# issue by number, and every docs/ file, Markdown link, anchor, section title and docs/method.md
# section (§n.m) a file cites exists. The self-test proves the check refuses each kind.
add_test(NAME doc_citations
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_doc_citations.sh ${PROJECT_SOURCE_DIR})
add_test(NAME doc_citations_selftest
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_doc_citations_selftest.sh
          ${CMAKE_CURRENT_SOURCE_DIR}/check_doc_citations.sh)
set_tests_properties(doc_citations doc_citations_selftest PROPERTIES TIMEOUT 120)
