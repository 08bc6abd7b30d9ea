# Robot models and plant backends. Transport-free; no DDS here.
add_library(consensus_plant
  src/planar_arm.cpp
  src/analytic_plant.cpp
  src/spd_solve.cpp
  src/mjcf.cpp
  src/sampled_arm.cpp
  src/mujoco_arm.cpp
)
target_include_directories(consensus_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_plant PUBLIC Eigen3::Eigen PRIVATE mujoco::mujoco)
