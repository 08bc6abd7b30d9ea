# Robot models and plant backends. No DDS here; the link backend's protocol is transport-free
# (link_protocol, authenticated by link_key's HMAC) and its transport a plain loopback UDP
# socket (udp_link, guarded by link_guard).
add_library(consensus_plant
  src/planar_arm.cpp
  src/analytic_plant.cpp
  src/spd_solve.cpp
  src/hardware_settings.cpp
  src/mjcf.cpp
  src/sampled_arm.cpp
  src/mujoco_arm.cpp
  src/link_key.cpp
  src/link_protocol.cpp
  src/link_guard.cpp
  src/udp_link.cpp
  src/link_robot.cpp
)
add_library(consensus::plant ALIAS consensus_plant)
target_include_directories(consensus_plant PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
# libcrypto: the link's HMAC-SHA-256 (link_key.cpp), the same OpenSSL 3 the security tools use.
find_package(OpenSSL 3 REQUIRED)
target_link_libraries(consensus_plant PUBLIC Eigen3::Eigen
  PRIVATE consensus_realtime consensus_net mujoco::mujoco OpenSSL::Crypto)
