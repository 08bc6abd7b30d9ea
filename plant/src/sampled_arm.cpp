#include "consensus/plant/sampled_arm.hpp"

#include <cmath>
#include <stdexcept>
#include <utility>

namespace consensus::plant {

namespace {

RobotStatus not_active(const char* call) {
  return RobotStatus::failure(RobotStatusCode::NotConfigured,
                              std::string("analytic arm: ") + call + " before activate()");
}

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
  if (state_ == State::Active)
    return RobotStatus::failure(RobotStatusCode::Rejected,
                                "analytic arm: configure() while active; deactivate() first");
  if (!(std::isfinite(period) && period > 0.0))
    return RobotStatus::failure(
        RobotStatusCode::Rejected,
        "analytic arm: the control period must be finite and > 0, got " + std::to_string(period));
  period_ = period;
  q_ = q0_;
  v_ = v0_;
  step_ = 0;
  failure_ = RobotStatus::success();
  state_ = State::Inactive;
  return RobotStatus::success();
}

RobotStatus AnalyticSampledArm::activate() {
  if (state_ == State::Unconfigured)
    return RobotStatus::failure(RobotStatusCode::NotConfigured,
                                "analytic arm: activate() before configure()");
  if (state_ == State::Failed) return failure_;
  state_ = State::Active;
  return RobotStatus::success();
}

RobotStatus AnalyticSampledArm::deactivate() {
  if (state_ == State::Active) state_ = State::Inactive;
  return RobotStatus::success();
}

RobotStatus AnalyticSampledArm::read(JointMeasurement& measurement) noexcept {
  if (state_ == State::Failed) return failure_;
  if (state_ != State::Active) return not_active("read()");
  measurement.sequence = step_;
  measurement.stamp = double(step_) * period_;
  measurement.q = q_;
  measurement.v = v_;
  return RobotStatus::success();
}

RobotStatus AnalyticSampledArm::write(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept {
  if (state_ == State::Failed) return failure_;
  if (state_ != State::Active) return not_active("write()");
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
    failure_ =
        RobotStatus::failure(RobotStatusCode::Failed,
                             "analytic arm: step " + std::to_string(step_) + ": " + error.what());
    state_ = State::Failed;
    return failure_;
  }
  if (!(qn_.allFinite() && vn_.allFinite())) {
    failure_ = RobotStatus::failure(
        RobotStatusCode::Failed,
        "analytic arm: non-finite state after step " + std::to_string(step_) +
            " (the torque or the velocity is too large for the integration step)");
    state_ = State::Failed;
    return failure_;
  }
  q_.swap(qn_);
  v_.swap(vn_);
  ++step_;
  return RobotStatus::success();
}

}  // namespace consensus::plant
