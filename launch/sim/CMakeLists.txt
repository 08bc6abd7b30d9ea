# consensus-sim: every robot's Agent in one process, the reference distributed runs must equal.
add_library(consensus_sim src/simulator.cpp)
add_library(consensus::sim ALIAS consensus_sim)
target_include_directories(consensus_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_sim PUBLIC consensus_run)

add_executable(consensus-sim sim_main.cpp)
target_link_libraries(consensus-sim PRIVATE consensus_sim consensus_recording CLI11::CLI11)
