# Speed targets are checked here, not by timed unit tests.
add_executable(bench_simulator bench_simulator.cpp)
target_link_libraries(bench_simulator PRIVATE consensus_sim benchmark::benchmark)
target_compile_definitions(bench_simulator PRIVATE CONSENSUS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
