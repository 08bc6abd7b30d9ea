# consensus-check: the pre-flight report of a scenario (logic in consensus_core, preflight.cpp).
add_executable(consensus-check check_main.cpp)
target_link_libraries(consensus-check PRIVATE consensus_core CLI11::CLI11)
