#pragma once
// The simulated robots an agent can drive in-process, built from its setup.
#include <memory>

#include "consensus/method/robot_setup.hpp"
#include "consensus/plant/plant.hpp"
#include "consensus/plant/robot_interface.hpp"

namespace consensus::method {

/// The continuous plant of `setup.links` (the analytic arm, whose one-function RK4 stage
/// shares the controller's trigonometry: docs/architecture.md).
std::unique_ptr<plant::ContinuousPlant> make_simulated_plant(const RobotSetup& setup);
/// The analytic or MuJoCo arm of `setup.hardware.backend` (physics step from
/// hardware.physics_step), at the robot's initial state. A link robot is reached by the agent
/// process, not built here: throws std::invalid_argument for it.
std::unique_ptr<plant::RobotInterface> make_simulated_robot(const RobotSetup& setup);
/// The same with the physics given (a link robot's stand-in runs hardware.physics).
std::unique_ptr<plant::RobotInterface> make_simulated_robot(const RobotSetup& setup,
                                                            plant::PlantBackend physics);

}  // namespace consensus::method
