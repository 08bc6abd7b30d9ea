#include "consensus/plant/sampled_arm.hpp"

#include <cmath>
#include <stdexcept>
#include <utility>

namespace consensus::plant {

namespace {

constexpr char kWho[] = "analytic arm";

}  // namespace

AnalyticSampledArm::AnalyticSampledArm(PlanarArmModel model, Eigen::VectorXd parameters,
                                       Eigen::VectorXd q0, Eigen::VectorXd v0, int substeps)
    : plant_(std::move(model), std::move(parameters)),
      q0_(std::move(q0)),
      v0_(std::move(v0)),
      substeps_(substeps) {
  const int n = plant_.dof();
  if (q0_.size() != n || v0_.size() != n)
    throw std::invalid_argument("AnalyticSampledArm: q0/v0 of size " + std::to_string(q0_.size()) +
                                "/" + std::to_string(v0_.size()) + " for a " + std::to_string(n) +
                                "-joint arm");
  if (substeps_ < 1)
    throw std::invalid_argument("AnalyticSampledArm: substeps must be >= 1, got " +
                                std::to_string(substeps_));
  q_ = q0_;
  v_ = v0_;
  for (Eigen::VectorXd* w :
       {&qn_, &vn_, &qs_, &vs_, &k1q_, &k1v_, &k2q_, &k2v_, &k3q_, &k3v_, &k4q_, &k4v_})
    w->setZero(n);
}

RobotStatus AnalyticSampledArm::configure(double period) {
  if (RobotStatus refused = lifecycle_.check_configure(kWho, period); !refused.ok()) return refused;
  period_ = period;
  q_ = q0_;
  v_ = v0_;
  step_ = 0;
  lifecycle_.configured_ok();
  return RobotStatus::success();
}

RobotStatus AnalyticSampledArm::activate() { return lifecycle_.activate(kWho); }

RobotStatus AnalyticSampledArm::deactivate() {
  lifecycle_.deactivate();
  return RobotStatus::success();
}

RobotStatus AnalyticSampledArm::read(JointMeasurement& measurement) noexcept {
  if (RobotStatus refused = lifecycle_.check_cycle("analytic arm: read() before activate()");
      !refused.ok())
    return refused;
  measurement.sequence = step_;
  measurement.stamp = double(step_) * period_;
  measurement.q = q_;
  measurement.v = v_;
  return RobotStatus::success();
}

RobotStatus AnalyticSampledArm::write(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept {
  if (RobotStatus refused = lifecycle_.check_cycle("analytic arm: write() before activate()");
      !refused.ok())
    return refused;
  if (tau.size() != dof())
    return RobotStatus::failure(RobotStatusCode::Rejected,
                                "analytic arm: tau of size " + std::to_string(tau.size()) +
                                    " for a " + std::to_string(dof()) + "-joint arm");
  if (!tau.allFinite())
    return RobotStatus::failure(RobotStatusCode::Rejected, "analytic arm: non-finite tau");

  const double h = period_ / double(substeps_);
  const double half = 0.5 * h, sixth = h / 6.0;
  qn_ = q_;
  vn_ = v_;
  try {  // AnalyticPlant throws when H is not positive definite
    for (int s = 0; s < substeps_; ++s) {
      k1q_ = vn_;
      plant_.acceleration(qn_, vn_, tau, k1v_);
      qs_ = qn_ + half * k1q_;
      vs_ = vn_ + half * k1v_;
      k2q_ = vs_;
      plant_.acceleration(qs_, vs_, tau, k2v_);
      qs_ = qn_ + half * k2q_;
      vs_ = vn_ + half * k2v_;
      k3q_ = vs_;
      plant_.acceleration(qs_, vs_, tau, k3v_);
      qs_ = qn_ + h * k3q_;
      vs_ = vn_ + h * k3v_;
      k4q_ = vs_;
      plant_.acceleration(qs_, vs_, tau, k4v_);
      qn_ += sixth * (k1q_ + 2.0 * k2q_ + 2.0 * k3q_ + k4q_);
      vn_ += sixth * (k1v_ + 2.0 * k2v_ + 2.0 * k3v_ + k4v_);
    }
  } catch (const std::exception& error) {
    return lifecycle_.fail(
        RobotStatus::failure(RobotStatusCode::Failed,
                             "analytic arm: step " + std::to_string(step_) + ": " + error.what()));
  }
  if (!(qn_.allFinite() && vn_.allFinite())) {
    return lifecycle_.fail(RobotStatus::failure(
        RobotStatusCode::Failed,
        "analytic arm: non-finite state after step " + std::to_string(step_) +
            " (the torque or the velocity is too large for the integration step)"));
  }
  q_.swap(qn_);
  v_.swap(vn_);
  ++step_;
  return RobotStatus::success();
}

}  // namespace consensus::plant
