# What the processes of a distributed run share. consensus_run needs no DDS (exit codes,
# timeouts, grant windows and sample batches, logging, stop signals): the launcher links only
# this and the config generator, so it does not load libddsc and its dependencies (~7 ms of
# dynamic linking before the first robot can start). consensus_session is the DDS side of a
# run (participant and topics), used by the agent and clock processes.
add_library(consensus_run STATIC
  src/process.cpp
  src/window.cpp
  src/discovery.cpp
)
target_include_directories(consensus_run PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_run PUBLIC consensus_scenario consensus_dds_config)

add_library(consensus_session STATIC src/session.cpp)
target_link_libraries(consensus_session PUBLIC consensus_run consensus_dds)
