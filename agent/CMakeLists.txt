# The method core: graph, delay queues, observer + adaptive controller, safeguards, the Agent
# (one robot's transport-free step), scenarios and run output. Used unchanged by the in-process
# reference simulator and by the DDS agent process.
add_library(consensus_core
  src/graph.cpp
  src/controller.cpp
  src/safeguards.cpp
  src/delay_queue.cpp
  src/agent.cpp
  src/scenario.cpp
  src/run_output.cpp
  src/simulator.cpp
  src/preflight.cpp
)
target_include_directories(consensus_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_core PUBLIC consensus_plant Eigen3::Eigen PRIVATE yaml-cpp nlohmann_json::nlohmann_json)
target_compile_definitions(consensus_core PRIVATE CONSENSUS_VERSION="${PROJECT_VERSION}")

add_executable(consensus-sim src/sim_main.cpp)
target_link_libraries(consensus-sim PRIVATE consensus_core CLI11::CLI11)
