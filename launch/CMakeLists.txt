# The distributed runtime: one process per robot (consensus-agent), the lockstep clock master
# (consensus-clock) and the launcher. It drives the transport-free core through the DDS layer
# (agent/dds); nothing here includes dds.h.
add_library(consensus_runtime STATIC
  src/session.cpp
  src/window.cpp
  src/agent_runtime.cpp
  src/clock_runtime.cpp
  src/launcher.cpp
)
target_include_directories(consensus_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_runtime PUBLIC consensus_core consensus_dds)

foreach(program agent clock launch)
  add_executable(consensus-${program} src/${program}_main.cpp)
  target_link_libraries(consensus-${program} PRIVATE consensus_runtime CLI11::CLI11)
endforeach()
