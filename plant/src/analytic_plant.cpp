#include "consensus/plant/analytic_plant.hpp"

#include <cstring>
#include <stdexcept>
#include <string>

#include "consensus/plant/spd_solve.hpp"

namespace consensus::plant {

AnalyticPlant::AnalyticPlant(PlanarArmModel model, Eigen::VectorXd parameters)
    : model_(std::move(model)),
      parameters_(std::move(parameters)),
      configuration_(std::make_shared<ArmConfiguration>(
          make_sized_workspace<PlanarArmDataT>(model_.dof(), model_))),
      work_(make_sized_workspace<Workspace>(model_.dof(), model_, *configuration_)) {
  if (parameters_.size() != model_.num_parameters())
    throw std::invalid_argument("AnalyticPlant: " + std::to_string(parameters_.size()) +
                                " parameters for a model with " +
                                std::to_string(model_.num_parameters()));
}

template <int N>
AnalyticPlant::Workspace<N>::Workspace(const PlanarArmModel& model, ArmConfiguration& configuration)
    : data(&std::get<PlanarArmDataT<N>>(configuration)),
      H(Sizes::Matrix::Zero(model.dof(), model.dof())),
      bias(Sizes::Vector::Zero(model.dof())),
      gravity(Sizes::Vector::Zero(model.dof())),
      prepared_q(Sizes::Vector::Zero(model.dof())) {}

template <int N>
void AnalyticPlant::Workspace<N>::prepare(const PlanarArmModel& model, const Eigen::VectorXd& a,
                                          const double* q) {
  const int n = data->dof();
  const Eigen::Map<const typename Sizes::Vector> q_n(q, n);
  // Bitwise equality (not ==, which would take -0.0 for 0.0): only the very same input.
  if (prepared && std::memcmp(prepared_q.data(), q, sizeof(double) * std::size_t(n)) == 0) return;
  prepared = false;
  update_configuration(model, *data, q_n);
  inertia(model, *data, a, H);
  if (!factor_spd_in_place<N>(H))
    throw std::domain_error("AnalyticPlant: inertia matrix is not positive definite");
  prepared_q = q_n;
  prepared = true;
}

template <int N>
void AnalyticPlant::Workspace<N>::acceleration(const PlanarArmModel& model,
                                               const Eigen::VectorXd& a, const double* q,
                                               const double* v, const double* tau, double* qdd) {
  using Map = Eigen::Map<const typename Sizes::Vector>;
  const int n = data->dof();
  const Map v_n(v, n), tau_n(tau, n);
  prepare(model, a, q);
  coriolis_product(model, *data, a, v_n, v_n, bias);
  gravity_torque(model, *data, a, gravity);
  bias = tau_n - bias - gravity;
  solve_factored<N>(H, bias, Eigen::Map<typename Sizes::Vector>(qdd, n));
}

void AnalyticPlant::prepare(const Eigen::Ref<const Eigen::VectorXd>& q) {
  std::visit([&](auto& work) { work.prepare(model_, parameters_, q.data()); }, work_);
}

void AnalyticPlant::acceleration(const Eigen::Ref<const Eigen::VectorXd>& q,
                                 const Eigen::Ref<const Eigen::VectorXd>& v,
                                 const Eigen::Ref<const Eigen::VectorXd>& tau,
                                 Eigen::Ref<Eigen::VectorXd> qdd) {
  // Ref<VectorXd> guarantees contiguous storage, so the fixed-size path may map it.
  std::visit(
      [&](auto& work) {
        work.acceleration(model_, parameters_, q.data(), v.data(), tau.data(), qdd.data());
      },
      work_);
}

}  // namespace consensus::plant
