#pragma once
// The lifecycle every RobotInterface backend goes through, in the spirit of ros2_control's
// lifecycle states: Unconfigured -> (configure) Inactive -> (activate) Active, and Failed once
// a cycle failed. A failure is latched: read(), write() and activate() return it until the
// next configure(). The backends keep their own words: `who` prefixes every message
// ("analytic arm", "mujoco arm", "link robot").
#include <cmath>
#include <string>
#include <utility>

#include "consensus/plant/robot_interface.hpp"

namespace consensus::plant {

class RobotLifecycle {
 public:
  enum class State { Unconfigured, Inactive, Active, Failed };

  State state() const { return state_; }
  bool configured() const { return state_ != State::Unconfigured; }
  bool active() const { return state_ == State::Active; }
  bool failed() const { return state_ == State::Failed; }

  /// Whether configure(period) may go ahead: Rejected while active or for a period that is
  /// not finite and positive.
  RobotStatus check_configure(const char* who, double period) const {
    if (active())
      return RobotStatus::failure(
          RobotStatusCode::Rejected,
          std::string(who) + ": configure() while active; deactivate() first");
    if (!(std::isfinite(period) && period > 0.0))
      return RobotStatus::failure(RobotStatusCode::Rejected,
                                  std::string(who) +
                                      ": the control period must be finite and > 0, got " +
                                      std::to_string(period));
    return RobotStatus::success();
  }

  /// configure() succeeded: Inactive, no failure.
  void configured_ok() {
    failure_ = RobotStatus::success();
    state_ = State::Inactive;
  }
  /// configure() started over (and may still fail): Unconfigured.
  void unconfigure() { state_ = State::Unconfigured; }

  /// NotConfigured before configure(), the latched failure once failed, else Active.
  RobotStatus activate(const char* who) {
    if (state_ == State::Unconfigured) return not_configured(who);
    if (state_ == State::Failed) return failure_;
    state_ = State::Active;
    return RobotStatus::success();
  }
  /// As activate(), but also from Failed (a backend that can retry, as the link).
  RobotStatus reactivate(const char* who) {
    if (state_ == State::Unconfigured) return not_configured(who);
    state_ = State::Active;
    return RobotStatus::success();
  }
  /// Active -> Inactive; whether it was active (a failure stays latched).
  bool deactivate() {
    if (state_ != State::Active) return false;
    state_ = State::Inactive;
    return true;
  }
  /// Any configured state -> Inactive, also from Failed (the failure is no longer returned).
  void stop() {
    if (state_ != State::Unconfigured) state_ = State::Inactive;
  }

  /// Whether a read()/write() may go ahead: the latched failure once failed, NotConfigured
  /// with `not_active_message` when not active.
  RobotStatus check_cycle(const char* not_active_message) const {
    if (state_ == State::Failed) return failure_;
    if (state_ != State::Active)
      return RobotStatus::failure(RobotStatusCode::NotConfigured, not_active_message);
    return RobotStatus::success();
  }

  /// Latches `failure` (Failed) and returns it.
  RobotStatus fail(RobotStatus failure) {
    failure_ = std::move(failure);
    state_ = State::Failed;
    return failure_;
  }
  const RobotStatus& failure() const { return failure_; }

 private:
  static RobotStatus not_configured(const char* who) {
    return RobotStatus::failure(RobotStatusCode::NotConfigured,
                                std::string(who) + ": activate() before configure()");
  }

  State state_ = State::Unconfigured;
  RobotStatus failure_;
};

}  // namespace consensus::plant
