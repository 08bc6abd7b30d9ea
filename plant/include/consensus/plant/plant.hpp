#pragma once
// The seam between the method and the robot it drives (ros2_control's hardware interface, in
// spirit). A ContinuousPlant exposes its dynamics so the agent integrates the plant together
// with its own observer and estimates (docs/method.md §6.1: the controller is re-evaluated at every
// RK4 stage). A sampled backend (a physics engine or a hardware link: torque held over a step,
// positions read at step ends) would implement a read/write cycle instead; the method code
// (agent/controller.hpp) only ever sees measured positions and returns torques, so it does not
// change when such a backend is added.
#include <Eigen/Core>

namespace consensus::plant {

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
};

}  // namespace consensus::plant
