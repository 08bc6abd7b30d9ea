# The project's one exception base (as libfranka's franka::Exception): consensus::error::Error,
# the few kinds of failure the programs tell apart, each with its exit status from
# base/exit_code, and the context (a robot, a file position) added once where it is known.
# At the bottom with base/exit_code, so that every layer can throw it.
add_library(consensus_error STATIC src/error.cpp)
add_library(consensus::error ALIAS consensus_error)
target_include_directories(consensus_error PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(consensus_error PUBLIC consensus_exit_code)
set_target_properties(consensus_error PROPERTIES POSITION_INDEPENDENT_CODE ON)
