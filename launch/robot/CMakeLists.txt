# consensus-robot: one simulated arm behind the link protocol (the robot side of the "link"
# backend; docs/hardware-protocol-draft.md, "Cycle"). It reads the scenario, so it sits in
# launch/, above the plant it serves.
add_executable(consensus-robot robot_main.cpp robot_server.cpp)
target_include_directories(consensus-robot PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(consensus-robot PRIVATE consensus_scenario consensus_plant consensus_realtime
  CLI11::CLI11 nlohmann_json::nlohmann_json)
