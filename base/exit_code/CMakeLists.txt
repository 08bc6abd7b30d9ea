# The exit statuses of every program of the project, one table (docs/architecture.md, "Exit
# statuses"). Header only, at the bottom with base/realtime, so that each program can use it.
add_library(consensus_exit_code INTERFACE)
add_library(consensus::exit_code ALIAS consensus_exit_code)
target_include_directories(consensus_exit_code INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
