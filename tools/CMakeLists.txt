# consensus-check: the pre-flight report of a scenario (logic in consensus_scenario, preflight.cpp).
add_executable(consensus-check check_main.cpp)
target_link_libraries(consensus-check PRIVATE consensus_scenario CLI11::CLI11)
