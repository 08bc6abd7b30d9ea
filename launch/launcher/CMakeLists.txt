# consensus-launch: plans a run, starts the clock and one agent per robot, supervises them and
# turns their files into a run folder. launch_plan.cpp decides (processes, command lines, DDS
# configs) and supervision.cpp judges (who failed first, why) as plain code; launcher.cpp does
# the OS work (posix_spawn, pipes, waitpid) behind supervision.hpp's
# ProcessTable. No DDS library: it only writes the Cyclone config.
# remote_hosts.cpp starts, watches and gathers the other hosts of a run over OpenSSH's client;
# run_recording.cpp follows the agents' CSVs into run.mcap and the live view.
find_package(OpenSSL 3 REQUIRED)
add_library(consensus_launcher STATIC launcher.cpp launch_plan.cpp supervision.cpp
  remote_hosts.cpp run_recording.cpp clock_offsets.cpp)
target_include_directories(consensus_launcher PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(consensus_launcher PUBLIC consensus_run consensus_security
  consensus_recording consensus_live PRIVATE consensus_realtime OpenSSL::Crypto nlohmann_json::nlohmann_json)
# What --version reports and the pre-flight compares across hosts (with the ELF build id).
target_compile_definitions(consensus_launcher PRIVATE CONSENSUS_VERSION="${PROJECT_VERSION}")

add_executable(consensus-launch launch_main.cpp)
target_link_libraries(consensus-launch PRIVATE consensus_launcher CLI11::CLI11)
