# What the processes of a run share, without DDS: the run folder (CSV, metrics, summary) and
# where it may be written, grant windows and sample batches, how a process reaches the others
# and how long it waits for them, logging, stop signals, DDS port discovery. The launcher and
# consensus-sim link only this (and the config generator), so they do not load libddsc and its
# dependencies (~7 ms of dynamic linking before the first robot can start). agent/session is
# the DDS side of a run (participant and topics), used by the agent and clock processes.
add_library(consensus_run STATIC
  src/run_output.cpp
  src/network_output.cpp
  src/run_target.cpp
  src/process.cpp
  src/window.cpp
  src/connection.cpp
  src/discovery.cpp
)
add_library(consensus::run ALIAS consensus_run)
target_include_directories(consensus_run PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_run PUBLIC consensus_scenario consensus_dds_config consensus_error
  PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(consensus_run PRIVATE CONSENSUS_VERSION="${PROJECT_VERSION}")
