cmake_minimum_required(VERSION 3.25)
project(consensus VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the simulator and agents are numerically heavy.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CONSENSUS_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CONSENSUS_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(CONSENSUS_WITH_DDS "Build the Cyclone DDS agents, clock and launcher" ON)

# Same scenario -> same bits on every host: no fused multiply-add contraction, no fast-math.
add_compile_options(-Wall -Wextra -Wpedantic -ffp-contract=off)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# The MuJoCo plant backend (Debian's libmujoco-dev, 2.2.x).
find_package(mujoco REQUIRED)

# Every program (and test) lands in build/bin, as under an install prefix: the launcher finds
# its siblings next to itself in both.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# Layers, bottom up (docs/architecture.md draws them; tests/include_direction.sh checks them).
add_subdirectory(base/exit_code)   # the exit statuses of every program
add_subdirectory(base/error)       # the one exception base and its kinds
add_subdirectory(base/net)         # IPv4 addresses and the one multicast test
add_subdirectory(base/realtime)    # clocks, sleeps and real-time scheduling of every process
add_subdirectory(plant)            # robot models and plant backends
if(CONSENSUS_WITH_DDS)
  find_package(CycloneDDS REQUIRED)
  add_subdirectory(idl)            # wire types
endif()
add_subdirectory(idl/dds)          # the one layer over Cyclone DDS's C API (its config part always)
add_subdirectory(agent/method)     # the method core, transport-free
add_subdirectory(agent/scenario)   # scenario files, per-robot setup, pre-flight
add_subdirectory(agent/run)        # what a run's processes share: run folders, windows, timeouts
if(CONSENSUS_WITH_DDS)
  add_subdirectory(agent/session)  # the DDS side of a run: participant and topics
  add_subdirectory(agent/process)  # consensus-agent
endif()
add_subdirectory(launch/recording) # run.mcap: the MCAP writer and the run's channels
add_subdirectory(launch/live)      # the live view: a Foxglove WebSocket server
add_subdirectory(launch/sim)       # consensus-sim, the in-process reference
add_subdirectory(launch/sweep)     # consensus-sweep: many simulator runs, one table
add_subdirectory(launch/robot)     # consensus-robot, a simulated arm behind the link protocol
if(CONSENSUS_WITH_DDS)
  add_subdirectory(launch/clock)     # consensus-clock
  add_subdirectory(launch/security)  # secure runs' material, consensus-security
  add_subdirectory(launch/launcher)  # consensus-launch
endif()
add_subdirectory(tools)

# Install (docs in README.md): programs, scenarios and the CMake package of the method core.
include(cmake/install.cmake)

if(CONSENSUS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(CONSENSUS_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
