# consensus_process: one robot's run over an abstract transport, what steps it in lockstep
# (Stepper) and what paces it in real time (Pacer). No DDS: the tests run it over a fake.
add_library(consensus_process STATIC
  src/sample_stream.cpp
  src/agent_run.cpp
  src/stepper.cpp
  src/pacer.cpp
)
target_include_directories(consensus_process PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_process PUBLIC consensus_run consensus_scenario consensus_realtime
  consensus_error)

# consensus-agent: one robot as its own OS process, the process library over DDS.
add_executable(consensus-agent agent_main.cpp agent_process.cpp dds_transport.cpp)
target_include_directories(consensus-agent PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(consensus-agent PRIVATE consensus_process consensus_session consensus_dds
  consensus_realtime CLI11::CLI11)
