#pragma once
// The analytic planar arm behind the sampled-data RobotInterface: write(tau) holds tau over one
// control period and advances the true dynamics H(q) qdd + C(q,qd) qd + g(q) = tau by `substeps`
// fixed steps of classic RK4; read() reports the state at the current step. Deterministic: the
// same inputs give the same bits (no allocation, no threads, no adaptive step in the cycle).
#include <cstdint>
#include <string>

#include "consensus/plant/analytic_plant.hpp"
#include "consensus/plant/robot_interface.hpp"
#include "consensus/plant/robot_lifecycle.hpp"

namespace consensus::plant {

class AnalyticSampledArm final : public RobotInterface {
 public:
  /// `parameters` is the true parameter vector a (see physical_parameters); (q0, v0) the state
  /// at step 0; `substeps` >= 1 RK4 steps per control period. Throws std::invalid_argument on
  /// wrong sizes or substeps < 1 (construction only: the cycle never throws).
  AnalyticSampledArm(PlanarArmModel model, Eigen::VectorXd parameters, Eigen::VectorXd q0,
                     Eigen::VectorXd v0, int substeps = 1);

  int dof() const override { return plant_.dof(); }
  const char* backend() const override { return "analytic"; }

  /// Rejected for a period that is not finite and positive, or while active. Otherwise resets
  /// the arm to (q0, v0) at step 0 and clears a latched failure.
  RobotStatus configure(double period) override;
  /// NotConfigured before configure().
  RobotStatus activate() override;
  /// Ends the cycle (the simulated arm just stops being advanced).
  RobotStatus deactivate() override;

  /// NotConfigured unless active; the latched failure after a failed write.
  RobotStatus read(JointMeasurement& measurement) noexcept override;
  /// NotConfigured unless active; Rejected for a tau of the wrong size or with a non-finite
  /// entry (the state does not move); Failed when the integration leaves the finite numbers or
  /// H stops being positive definite: the state stays at the last good step and the failure is
  /// latched until the next configure().
  RobotStatus write(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept override;

  const Eigen::VectorXd& q() const { return q_; }
  const Eigen::VectorXd& v() const { return v_; }
  std::int64_t step() const { return step_; }
  int substeps() const { return substeps_; }
  double period() const { return period_; }

 private:
  AnalyticPlant plant_;
  Eigen::VectorXd q0_, v0_;
  int substeps_;
  double period_ = 0.0;
  RobotLifecycle lifecycle_;
  Eigen::VectorXd q_, v_;
  std::int64_t step_ = 0;
  // RK4 workspace, sized once.
  Eigen::VectorXd qn_, vn_, qs_, vs_, k1q_, k1v_, k2q_, k2v_, k3q_, k3v_, k4q_, k4v_;
};

}  // namespace consensus::plant
