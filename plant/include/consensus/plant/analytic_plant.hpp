#pragma once
// Simulated robot: the planar arm's true dynamics H(q) qdd + C(q,qd) qd + g(q) = tau.
#include <memory>

#include "consensus/plant/planar_arm.hpp"
#include "consensus/plant/plant.hpp"
#include "consensus/plant/sizes.hpp"

namespace consensus::plant {

class AnalyticPlant final : public ContinuousPlant {
 public:
  /// `parameters` is the true parameter vector a (see physical_parameters).
  AnalyticPlant(PlanarArmModel model, Eigen::VectorXd parameters);

  int dof() const override { return model_.dof(); }
  const PlanarArmModel& model() const { return model_; }
  const Eigen::VectorXd& parameters() const { return parameters_; }

  void acceleration(const Eigen::Ref<const Eigen::VectorXd>& q,
                    const Eigen::Ref<const Eigen::VectorXd>& v,
                    const Eigen::Ref<const Eigen::VectorXd>& tau,
                    Eigen::Ref<Eigen::VectorXd> qdd) override;
  /// Configures and factorises H at q; an acceleration() at the same q (same bits) reuses it.
  void prepare(const Eigen::Ref<const Eigen::VectorXd>& q) override;
  /// The arm's trigonometry, which an observer of the same model may share
  /// (ObserverController::share_configuration).
  const std::shared_ptr<ArmConfiguration>& configuration() const { return configuration_; }

 private:
  /// The dynamics for N joints (sizes.hpp), with its preallocated workspace.
  template <int N>
  struct Workspace {
    using Sizes = ArmSizes<N>;
    Workspace(const PlanarArmModel& model, ArmConfiguration& configuration);
    /// Trigonometry and the factor L of H at q, unless they are of q already.
    void prepare(const PlanarArmModel& model, const Eigen::VectorXd& a, const double* q);
    void acceleration(const PlanarArmModel& model, const Eigen::VectorXd& a, const double* q,
                      const double* v, const double* tau, double* qdd);
    PlanarArmDataT<N>* data;   ///< in configuration_
    typename Sizes::Matrix H;  ///< L of H = L L' at prepared_q
    typename Sizes::Vector bias, gravity, prepared_q;
    bool prepared = false;
  };

  PlanarArmModel model_;
  Eigen::VectorXd parameters_;
  std::shared_ptr<ArmConfiguration> configuration_;
  SizedWorkspace<Workspace> work_;
};

}  // namespace consensus::plant
