#pragma once
// The seam between the method and the robot it drives (ros2_control's hardware interface, in
// spirit). A ContinuousPlant exposes its dynamics so the agent integrates the plant together
// with its own observer and estimates (docs/method.md: the controller is re-evaluated at every
// RK4 stage). A sampled backend (a physics engine or a hardware link: torque held over a step,
// positions read at step ends) implements a read/write cycle instead (robot_interface.hpp).
// Either way the method code (agent/method's controller) only ever sees measured positions and
// returns torques, so it does not change when a backend is added.
#include <Eigen/Core>
#include <memory>

#include "consensus/plant/planar_arm.hpp"

namespace consensus::plant {

/// What drives a continuous plant during one RK4 stage: the agent's controller, seen from the
/// plant. It gets the measured position and nothing else of the plant.
class TorqueSource {
 public:
  /// The torque (dof entries, valid until the next call) at measured position q.
  virtual const double* torque(const double* q) = 0;

 protected:
  ~TorqueSource() = default;
};

class ContinuousPlant {
 public:
  virtual ~ContinuousPlant() = default;
  virtual int dof() const = 0;
  /// Joint accelerations qdd for state (q, v) under torque tau. Has no effect on any state the
  /// caller can observe, so RK4 may call it at any stage in any order.
  virtual void acceleration(const Eigen::Ref<const Eigen::VectorXd>& q,
                            const Eigen::Ref<const Eigen::VectorXd>& v,
                            const Eigen::Ref<const Eigen::VectorXd>& tau,
                            Eigen::Ref<Eigen::VectorXd> qdd) = 0;
  /// A hint that acceleration() is called next at position q: a backend may start the work
  /// that depends on q alone (trigonometry, factorising the inertia) so that it overlaps the
  /// caller's computation of tau. Results never depend on whether or when it was called.
  virtual void prepare(const Eigen::Ref<const Eigen::VectorXd>& q) { (void)q; }
  /// One RK4 stage at state (q, v) (dof entries each): the torque `source` computes at q, then
  /// the accelerations under it into qdd. The same as prepare(q), source.torque(q) and
  /// acceleration(q, v, tau, qdd), which is what this default does; a backend may override it
  /// with one function over its own workspace (AnalyticPlant), giving the same bits.
  virtual void stage(const double* q, const double* v, TorqueSource& source, double* qdd);
  /// The trigonometry this plant computes for each stage's q, which a controller of an arm
  /// with the same structure (joint count, gravity) may share instead of computing it again
  /// (ObserverController::share_configuration); null when the plant has none to offer.
  virtual std::shared_ptr<ArmConfiguration> arm_configuration() const { return nullptr; }
};

inline void ContinuousPlant::stage(const double* q, const double* v, TorqueSource& source,
                                   double* qdd) {
  using In = Eigen::Map<const Eigen::VectorXd>;
  const int n = dof();
  prepare(In(q, n));  // its q-only work overlaps the controller's
  const double* tau = source.torque(q);
  acceleration(In(q, n), In(v, n), In(tau, n), Eigen::Map<Eigen::VectorXd>(qdd, n));
}

}  // namespace consensus::plant
