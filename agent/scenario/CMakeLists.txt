# Scenario files: the YAML loader and its schema table, the per-robot setup resolved from a
# scenario, and the pre-flight check. Shared by every program (consensus-sim, consensus-agent,
# consensus-clock, consensus-launch, consensus-robot, consensus-check). The hosts' addresses
# are parsed by base/net.
add_library(consensus_scenario
  src/scenario.cpp
  src/preflight.cpp
)
add_library(consensus::scenario ALIAS consensus_scenario)
target_include_directories(consensus_scenario PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_scenario PUBLIC consensus_method consensus_exit_code consensus_error
  PRIVATE consensus_net yaml-cpp)
