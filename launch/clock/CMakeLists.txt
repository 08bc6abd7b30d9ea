# consensus-clock: the lockstep clock master.
add_executable(consensus-clock clock_main.cpp clock_master.cpp)
target_include_directories(consensus-clock PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(consensus-clock PRIVATE consensus_session consensus_dds consensus_realtime
  CLI11::CLI11)
