# IPv4 addresses, parsed strictly, and the one multicast predicate: the scenario's host
# addresses, the DDS config's interface and peers, the link's UDP endpoints and the live view's
# listen address all use these. At the bottom, without DDS or sockets, so every layer can.
add_library(consensus_net STATIC src/ipv4.cpp)
add_library(consensus::net ALIAS consensus_net)
target_include_directories(consensus_net PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(consensus_net PROPERTIES POSITION_INDEPENDENT_CODE ON)
