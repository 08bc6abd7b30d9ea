# consensus_clock: the clock master's supervision of a run over an abstract transport
# (admission, grants, heartbeats, the stop). No DDS: the tests run it over a fake.
add_library(consensus_clock STATIC src/supervisor.cpp)
target_include_directories(consensus_clock PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_clock PUBLIC consensus_run consensus_scenario consensus_realtime)

# consensus-clock: the clock master process, the supervision over DDS.
add_executable(consensus-clock clock_main.cpp clock_master.cpp dds_clock_transport.cpp)
target_include_directories(consensus-clock PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(consensus-clock PRIVATE consensus_clock consensus_session consensus_dds
  consensus_realtime CLI11::CLI11)
