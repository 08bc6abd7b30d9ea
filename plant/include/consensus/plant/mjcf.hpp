#pragma once
// The MJCF (MuJoCo XML) of a planar arm, in the conventions of planar_arm.hpp: hinges about z,
// the arm in the x-y plane with q = 0 along +x, gravity along -y. MuJoCo then computes the same
// H(q), C(q,qd) qd and g(q) as the analytic model (tests/test_mujoco_crosscheck.cpp).
#include <string>
#include <vector>

#include "consensus/plant/planar_arm.hpp"

namespace consensus::plant {

/// One body per link, each with one hinge and an explicit inertial (no geoms, so no contacts;
/// contacts are disabled as well). Damping, armature, stiffness and friction loss are written
/// out as 0 so no MuJoCo default adds a term. A motor (torque) actuator drives every joint:
/// gear 1, unlimited ctrl, so ctrl[j] is the joint torque tau_j. integrator="RK4" with the given
/// `timestep` [s]. Every double is written with 17 significant digits (exact round trip).
/// Throws std::invalid_argument for no links or a timestep that is not finite and positive.
std::string planar_arm_mjcf(const std::vector<LinkParameters>& links, double gravity,
                            double timestep);

}  // namespace consensus::plant
