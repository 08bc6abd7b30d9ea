#include "consensus/plant/analytic_plant.hpp"

#include <stdexcept>
#include <string>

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

void AnalyticPlant::stage(const double* q, const double* v, TorqueSource& source, double* qdd) {
  std::visit([&](auto& work) { work.stage(model_, parameters_, q, v, source, qdd); }, work_);
}

template <int N>
void AnalyticPlant::Workspace<N>::stage(const PlanarArmModel& model, const Eigen::VectorXd& a,
                                        const double* q, const double* v, TorqueSource& source,
                                        double* qdd) {
  prepare(model, a, q);  // its sqrt/divide chain overlaps the source's work
  acceleration(model, a, q, v, source.torque(q), qdd);
}

}  // namespace consensus::plant
