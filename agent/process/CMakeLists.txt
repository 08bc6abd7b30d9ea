# consensus-agent: one robot as its own OS process, the method's Agent moved over DDS.
add_executable(consensus-agent agent_main.cpp agent_process.cpp)
target_include_directories(consensus-agent PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(consensus-agent PRIVATE consensus_session consensus_dds consensus_realtime
  CLI11::CLI11)
