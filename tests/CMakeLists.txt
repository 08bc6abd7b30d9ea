include(GoogleTest)
find_package(mujoco REQUIRED)

# One test file per algorithm (Pinocchio style); each is its own executable so a crash in one
# does not hide the others.
function(consensus_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE consensus_core GTest::gtest_main ${ARGN})
  target_compile_definitions(${name} PRIVATE
    CONSENSUS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CONSENSUS_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

consensus_test(test_planar_arm)
consensus_test(test_mujoco_crosscheck mujoco::mujoco)
consensus_test(test_graph)
consensus_test(test_delay_queue)
consensus_test(test_controller)
consensus_test(test_observer)
consensus_test(test_scenario)
consensus_test(test_simulator)
