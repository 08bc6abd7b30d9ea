// Uses the installed method core: the plant's inertia matrix of a two-link arm and the
// controller's default gains.
#include <Eigen/Core>
#include <cmath>
#include <iostream>

#include "consensus/method/controller.hpp"
#include "consensus/plant/planar_arm.hpp"

int main() {
  namespace plant = consensus::plant;
  const plant::PlanarArmModel model(2, 0.0);
  const std::vector<plant::LinkParameters> links(2, plant::LinkParameters::uniform_rod(1.0, 1.0));
  const Eigen::VectorXd a = plant::physical_parameters(model, links);
  plant::PlanarArmData data(model);
  update_configuration(model, data, Eigen::Vector2d(0.3, -0.2));
  Eigen::MatrixXd H(2, 2);
  inertia(model, data, a, H);

  const consensus::method::ControllerGains gains;
  std::cout << "parameters " << model.num_parameters() << ", H = [" << H(0, 0) << " " << H(0, 1)
            << "; " << H(1, 0) << " " << H(1, 1) << "], alpha " << gains.alpha << "\n";
  const bool ok = model.num_parameters() == 3 && std::abs(H(0, 1) - H(1, 0)) < 1e-12 &&
                  H(0, 0) > 0.0 && H(1, 1) > 0.0;
  return ok ? 0 : 1;
}
