# The fuzz targets as their own small CMake project, built with Debian's clang 14
# and libFuzzer by tests/fuzz/run_fuzz.sh (a ctest test of the main build): the main build
# stays gcc, and this one compiles only the layers the two targets need, with ASan and UBSan.
cmake_minimum_required(VERSION 3.25)
project(consensus_fuzz LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): CXX=clang++-14 CC=clang-14")
endif()
set(root ${CMAKE_CURRENT_SOURCE_DIR}/../..)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(mujoco REQUIRED)
find_package(CycloneDDS REQUIRED)

# The fuzzed layers (scenario I/O, the wire and DDS layer) are instrumented for coverage
# (fuzzer-no-link) and checked by ASan and UBSan; the layers below them (robot models, method
# core, real-time helpers) are only linked in, so they are compiled plainly, which halves the build.
add_compile_options(-ffp-contract=off)
set(consensus_fuzzed_flags -g -O1 -fno-omit-frame-pointer
    -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
add_link_options(-fsanitize=address,undefined)

set(CONSENSUS_WITH_DDS ON)  # idl/dds builds its DDS side only then
add_subdirectory(${root}/base/exit_code exit_code)
add_subdirectory(${root}/base/realtime realtime)
add_subdirectory(${root}/base/error error)
add_subdirectory(${root}/base/net net)
add_subdirectory(${root}/plant plant)
add_subdirectory(${root}/idl idl)
add_subdirectory(${root}/idl/dds dds)
add_subdirectory(${root}/agent/method method)
add_subdirectory(${root}/agent/scenario scenario)

foreach(target consensus_scenario consensus_dds_config consensus_dds consensus_idl)
  target_compile_options(${target} PRIVATE ${consensus_fuzzed_flags})
endforeach()

add_executable(fuzz_scenario_loader fuzz_scenario_loader.cpp)
target_link_libraries(fuzz_scenario_loader PRIVATE consensus_scenario)
add_executable(fuzz_agent_sample ${root}/idl/dds/src/fuzz/fuzz_agent_sample.cpp)
target_link_libraries(fuzz_agent_sample PRIVATE consensus_dds)
foreach(target fuzz_scenario_loader fuzz_agent_sample)
  target_compile_options(${target} PRIVATE ${consensus_fuzzed_flags})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
