#include "consensus/plant/planar_arm.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace consensus::plant {

LinkParameters LinkParameters::uniform_rod(double mass, double length) {
  return LinkParameters{mass, length, 0.5 * length, mass * length * length / 12.0};
}

PlanarArmModel::PlanarArmModel(int dof, double gravity) : dof_(dof), gravity_(gravity) {
  if (dof < 1)
    throw std::invalid_argument("PlanarArmModel: dof must be >= 1, got " + std::to_string(dof));
  diagonal_index_.resize(dof);
  for (int k = 0; k < dof; ++k) {
    diagonal_index_[k] = diagonal_parameter_index(dof, k);
    for (int l = k + 1; l < dof; ++l) {
      Pair pair;
      pair.k = k;
      pair.l = l;
      pair.parameter = pair_parameter_index(dof, k, l);
      pair.pattern.resize(dof, dof);
      for (int i = 0; i < dof; ++i)
        for (int j = 0; j < dof; ++j) pair.pattern(i, j) = coupling_pattern(i, j, k, l);
      pairs_.push_back(std::move(pair));
    }
  }
  num_inertial_ = diagonal_parameter_index(dof, dof);
  num_parameters_ = num_inertial_ + (has_gravity() ? dof : 0);
}

Eigen::VectorXd physical_parameters(const PlanarArmModel& model,
                                    const std::vector<LinkParameters>& links) {
  const int n = model.dof();
  if (int(links.size()) != n)
    throw std::invalid_argument("physical_parameters: " + std::to_string(links.size()) +
                                " links for a " + std::to_string(n) + "-joint model");
  // mass_beyond[k] = sum of the masses of the links after k.
  Eigen::VectorXd mass_beyond = Eigen::VectorXd::Zero(n);
  for (int k = n - 2; k >= 0; --k) mass_beyond[k] = mass_beyond[k + 1] + links[k + 1].mass;
  Eigen::VectorXd beta_diag(n), mu(n);
  for (int k = 0; k < n; ++k) {
    const LinkParameters& link = links[k];
    beta_diag[k] =
        link.inertia + link.mass * link.com * link.com + link.length * link.length * mass_beyond[k];
    mu[k] = link.mass * link.com + link.length * mass_beyond[k];
  }
  Eigen::VectorXd a = Eigen::VectorXd::Zero(model.num_parameters());
  double tail = 0.0;
  for (int m = n - 1; m >= 0; --m) {
    tail += beta_diag[m];
    a[model.diagonal_parameter(m)] = tail;
  }
  for (const auto& pair : model.pairs()) a[pair.parameter] = links[pair.k].length * mu[pair.l];
  if (model.has_gravity())
    for (int m = 0; m < n; ++m) a[model.gravity_parameter(m)] = mu[m];
  return a;
}

template struct PlanarArmDataT<Eigen::Dynamic>;
template void update_configuration<Eigen::Dynamic>(const PlanarArmModel&, PlanarArmData&,
                                                   const ArmSizes<Eigen::Dynamic>::VectorIn&);
template void inertia<Eigen::Dynamic>(const PlanarArmModel&, const PlanarArmData&,
                                      const Eigen::Ref<const Eigen::VectorXd>&,
                                      ArmSizes<Eigen::Dynamic>::MatrixOut);
template void coriolis_product<Eigen::Dynamic>(const PlanarArmModel&, PlanarArmData&,
                                               const Eigen::Ref<const Eigen::VectorXd>&,
                                               const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                               const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                               ArmSizes<Eigen::Dynamic>::VectorOut);
template void gravity_torque<Eigen::Dynamic>(const PlanarArmModel&, const PlanarArmData&,
                                             const Eigen::Ref<const Eigen::VectorXd>&,
                                             ArmSizes<Eigen::Dynamic>::VectorOut);
template void regressor<Eigen::Dynamic>(const PlanarArmModel&, PlanarArmData&,
                                        const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                        const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                        const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                        ArmSizes<Eigen::Dynamic>::RegressorOut);

void coriolis_matrix(const PlanarArmModel& model, PlanarArmData& data,
                     const Eigen::Ref<const Eigen::VectorXd>& a,
                     const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::MatrixXd> C) {
  const int n = model.dof();
  Eigen::VectorXd unit = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd column(n);
  for (int j = 0; j < n; ++j) {
    unit.setZero();
    unit[j] = 1.0;
    coriolis_product(model, data, a, x, unit, column);
    C.col(j) = column;
  }
}

}  // namespace consensus::plant
