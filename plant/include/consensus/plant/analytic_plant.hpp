#pragma once
// Simulated robot: the planar arm's true dynamics H(q) qdd + C(q,qd) qd + g(q) = tau.
#include <cstring>
#include <memory>
#include <stdexcept>

#include "consensus/plant/planar_arm.hpp"
#include "consensus/plant/plant.hpp"
#include "consensus/plant/sizes.hpp"
#include "consensus/plant/spd_solve.hpp"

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
  /// prepare, the source's torque and acceleration in one function over the sized workspace
  /// (docs/architecture.md, "One function per RK4 stage"): the same operations, so the bits of
  /// the three calls.
  void stage(const double* q, const double* v, TorqueSource& source, double* qdd) override;
  /// The arm's trigonometry, configured at every stage's q before the source is asked.
  std::shared_ptr<ArmConfiguration> arm_configuration() const override { return configuration_; }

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
    /// stage() for N joints, inlined into one function.
    [[gnu::flatten]] void stage(const PlanarArmModel& model, const Eigen::VectorXd& a,
                                const double* q, const double* v, TorqueSource& source,
                                double* qdd);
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

template <int N>
inline AnalyticPlant::Workspace<N>::Workspace(const PlanarArmModel& model,
                                              ArmConfiguration& configuration)
    : data(&std::get<PlanarArmDataT<N>>(configuration)),
      H(Sizes::Matrix::Zero(model.dof(), model.dof())),
      bias(Sizes::Vector::Zero(model.dof())),
      gravity(Sizes::Vector::Zero(model.dof())),
      prepared_q(Sizes::Vector::Zero(model.dof())) {}

template <int N>
inline void AnalyticPlant::Workspace<N>::prepare(const PlanarArmModel& model,
                                                 const Eigen::VectorXd& a, const double* q) {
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
inline void AnalyticPlant::Workspace<N>::acceleration(const PlanarArmModel& model,
                                                      const Eigen::VectorXd& a, const double* q,
                                                      const double* v, const double* tau,
                                                      double* qdd) {
  using Map = Eigen::Map<const typename Sizes::Vector>;
  const int n = N == Eigen::Dynamic ? data->dof() : N;  // a constant where it is one
  const Map v_n(v, n), tau_n(tau, n);
  prepare(model, a, q);
  coriolis_product(model, *data, a, v_n, v_n, bias);
  gravity_torque(model, *data, a, gravity);
  // Elementwise as scalars: tau and the Coriolis product were just stored one joint at a time.
  for (int k = 0; k < n; ++k) bias[k] = tau_n[k] - bias[k] - gravity[k];
  solve_factored<N>(H, bias, Eigen::Map<typename Sizes::Vector>(qdd, n));
}

}  // namespace consensus::plant
