#include "consensus/plant/analytic_plant.hpp"

#include <stdexcept>
#include <string>

#include "consensus/plant/spd_solve.hpp"

namespace consensus::plant {

AnalyticPlant::AnalyticPlant(PlanarArmModel model, Eigen::VectorXd parameters)
    : model_(std::move(model)),
      parameters_(std::move(parameters)),
      data_(model_),
      H_(model_.dof(), model_.dof()),
      bias_(model_.dof()),
      gravity_(model_.dof()) {
  if (parameters_.size() != model_.num_parameters())
    throw std::invalid_argument("AnalyticPlant: " + std::to_string(parameters_.size()) +
                                " parameters for a model with " +
                                std::to_string(model_.num_parameters()));
}

void AnalyticPlant::acceleration(const Eigen::Ref<const Eigen::VectorXd>& q,
                                 const Eigen::Ref<const Eigen::VectorXd>& v,
                                 const Eigen::Ref<const Eigen::VectorXd>& tau,
                                 Eigen::Ref<Eigen::VectorXd> qdd) {
  update_configuration(model_, data_, q);
  inertia(model_, data_, parameters_, H_);
  coriolis_product(model_, data_, parameters_, v, v, bias_);
  gravity_torque(model_, data_, parameters_, gravity_);
  bias_ = tau - bias_ - gravity_;
  if (!solve_spd_in_place(H_, bias_, qdd))
    throw std::domain_error("AnalyticPlant: inertia matrix is not positive definite");
}

}  // namespace consensus::plant
