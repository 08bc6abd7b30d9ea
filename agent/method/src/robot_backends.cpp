#include "consensus/method/robot_backends.hpp"

#include <stdexcept>
#include <string>

#include "consensus/plant/analytic_plant.hpp"
#include "consensus/plant/mujoco_arm.hpp"
#include "consensus/plant/sampled_arm.hpp"

namespace consensus::method {

std::unique_ptr<plant::ContinuousPlant> make_simulated_plant(const RobotSetup& setup) {
  return std::make_unique<plant::AnalyticPlant>(setup.model, setup.true_parameters);
}

std::unique_ptr<plant::RobotInterface> make_simulated_robot(const RobotSetup& setup) {
  return make_simulated_robot(setup, setup.hardware.backend);
}

std::unique_ptr<plant::RobotInterface> make_simulated_robot(const RobotSetup& setup,
                                                            plant::PlantBackend physics) {
  const int substeps = plant::physics_substeps(setup.step, setup.hardware.physics_step);
  switch (physics) {
    case plant::PlantBackend::Analytic:
      return std::make_unique<plant::AnalyticSampledArm>(setup.model, setup.true_parameters,
                                                         setup.q0, setup.v0, substeps);
    case plant::PlantBackend::Mujoco:
      return std::make_unique<plant::MujocoArm>(setup.links, setup.model.gravity(), setup.q0,
                                                setup.v0, substeps);
    case plant::PlantBackend::Link:
      break;
  }
  throw std::invalid_argument("robot " + std::to_string(setup.id) +
                              ": a link robot is reached through consensus-robot, not simulated "
                              "in-process");
}

}  // namespace consensus::method
