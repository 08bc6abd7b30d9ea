# The method core (consensus::method): graph, delay queues, observer + adaptive controller,
# safeguards and the Agent (one robot's transport-free step). It knows nothing of scenario
# files, transport or processes; the in-process simulator and the DDS agent process both drive
# it through the same calls.
add_library(consensus_method
  src/graph.cpp
  src/controller.cpp
  src/safeguards.cpp
  src/delay_queue.cpp
  src/network_model.cpp
  src/agent.cpp
  src/agent_pair.cpp
  src/robot_backends.cpp
)
add_library(consensus::method ALIAS consensus_method)
target_include_directories(consensus_method PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(consensus_method PUBLIC consensus_plant consensus_error Eigen3::Eigen)
