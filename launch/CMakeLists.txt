# The distributed runtime: one process per robot (consensus-agent), the lockstep clock master
# (consensus-clock) and the launcher. It drives the transport-free core through the DDS layer
# (agent/dds); nothing here includes dds.h.
# The launcher needs no DDS (it only generates the config), so it does not load libddsc and
# its dependencies (~7 ms of dynamic linking before the first robot can start).
add_library(consensus_launcher STATIC
  src/process.cpp
  src/window.cpp
  src/launcher.cpp
)
target_include_directories(consensus_launcher PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_launcher PUBLIC consensus_core consensus_dds_config)

add_library(consensus_runtime STATIC
  src/session.cpp
  src/agent_runtime.cpp
  src/clock_runtime.cpp
)
target_link_libraries(consensus_runtime PUBLIC consensus_launcher consensus_dds)

foreach(program agent clock)
  add_executable(consensus-${program} src/${program}_main.cpp)
  target_link_libraries(consensus-${program} PRIVATE consensus_runtime CLI11::CLI11)
endforeach()
add_executable(consensus-launch src/launch_main.cpp)
target_link_libraries(consensus-launch PRIVATE consensus_launcher CLI11::CLI11)
