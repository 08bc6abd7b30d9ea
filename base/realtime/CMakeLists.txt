# Real-time helpers every process uses: the monotonic clock, absolute sleeps, SCHED_FIFO and
# memory locking where permitted (and saying so when not), loop statistics. No other project
# library below it.
add_library(consensus_realtime STATIC src/realtime.cpp)
add_library(consensus::realtime ALIAS consensus_realtime)
target_include_directories(consensus_realtime PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(consensus_realtime PROPERTIES POSITION_INDEPENDENT_CODE ON)
