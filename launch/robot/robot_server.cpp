#include "robot_server.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace consensus::robot {

using plant::HardwareSettings;
using plant::LinkCounters;
using plant::LinkDecodeResult;
using plant::LinkFaultCode;
using plant::LinkHeader;
using plant::LinkKey;
using plant::LinkRefusal;
using plant::RobotInterface;
using plant::RobotStatus;
using plant::SequenceTracker;
using plant::UdpAddress;
using plant::UdpEndpoint;
using plant::UdpResult;
using plant::UdpStatus;
namespace command_flags = plant::command_flags;
using plant::kLinkDecodeResultCount;
namespace state_flags = plant::state_flags;
using plant::to_string;

namespace {

using Clock = std::chrono::steady_clock;
constexpr std::chrono::milliseconds kPoll{100};
/// Free run: the robot exits this many periods after its watchdog stopped the arm, so the
/// agent sees a few faulted states first.
constexpr int kPeriodsAfterFault = 5;

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

std::string number(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", x);
  return text;
}

}  // namespace

RobotServer::RobotServer(std::unique_ptr<RobotInterface> arm, int robot_id, double period,
                         HardwareSettings hardware, UdpEndpoint endpoint, const LinkKey& key)
    : arm_(std::move(arm)),
      robot_id_(robot_id),
      dof_(arm_ ? arm_->dof() : 0),
      period_(period),
      hardware_(std::move(hardware)),
      endpoint_(std::move(endpoint)),
      mac_(key),
      guard_("robot " + std::to_string(robot_id)),
      rng_(hardware_.noise_seed) {
  if (!arm_) throw std::invalid_argument("RobotServer: no arm");
  if (!(std::isfinite(period) && period > 0.0))
    throw std::invalid_argument("RobotServer: the period must be finite and > 0");
  if (hardware_.torque_limit.size() != 0 && hardware_.torque_limit.size() != dof_)
    throw std::invalid_argument("RobotServer: torque_limit has " +
                                std::to_string(hardware_.torque_limit.size()) + " entries for a " +
                                std::to_string(dof_) + "-joint arm");
  held_tau_.setZero(dof_);
  clamped_.setZero(dof_);
  command_.tau.setZero(dof_);
  state_.q.setZero(dof_);
  state_.v.setZero(dof_);
  state_.robot_id = std::uint32_t(robot_id);
}

void RobotServer::log(const std::string& text) const {
  std::fprintf(stderr, "%s\n", text.c_str());
  std::fflush(stderr);
}

double RobotServer::gaussian() {
  // Box-Muller by hand (std::normal_distribution's algorithm is implementation-defined): the
  // same seed gives the same noise with any standard library; only libm's log/cos/sqrt remain.
  const double u1 = double((rng_() >> 11) + 1) * 0x1.0p-53;  // (0, 1]
  const double u2 = double(rng_() >> 11) * 0x1.0p-53;        // [0, 1)
  constexpr double kTwoPi = 6.283185307179586476925286766559;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(kTwoPi * u2);
}

void RobotServer::set_fault(std::uint16_t flag, LinkFaultCode code) {
  if (fault_ == LinkFaultCode::None) fault_ = code;
  fault_flags_ |= flag;
  held_tau_.setZero();
}

void RobotServer::encode_current_state() {
  const RobotStatus read = arm_->read(measurement_);
  if (read.ok()) {
    state_.q = measurement_.q;
    state_.v = measurement_.v;
  }  // else: the arm latched a failure (set_fault was called); keep the last good state
  const double resolution = hardware_.encoder_resolution;
  if (resolution > 0.0)
    for (int i = 0; i < dof_; ++i) state_.q[i] = resolution * std::round(state_.q[i] / resolution);
  if (hardware_.encoder_noise > 0.0)
    for (int i = 0; i < dof_; ++i) state_.q[i] += hardware_.encoder_noise * gaussian();
  state_.session_id = session_id_;
  state_.sequence = std::uint64_t(step_);
  state_.stamp = double(step_) * period_;
  state_.flags = fault_flags_ ? fault_flags_ : state_flags::kActive;
  state_.fault = fault_;
  state_.counter = ++counter_;
  state_fresh_ = true;
  state_size_ = encode_state(state_, mac_, state_buffer_.data(), state_buffer_.size());
}

void RobotServer::send_state() {
  if (!has_session_ || state_size_ == 0) return;
  // Every datagram its own counter, a re-sent state too: the agent refuses a counter twice.
  if (!state_fresh_ && !restamp(state_buffer_.data(), state_size_, ++counter_, mac_)) return;
  state_fresh_ = false;
  const UdpResult sent = endpoint_.send_to(guard_.peer(), state_buffer_.data(), state_size_);
  if (sent.ok()) ++states_sent_;
}

void RobotServer::advance(const Eigen::VectorXd& tau) {
  clamped_ = tau;
  if (hardware_.torque_limit.size() == dof_)
    for (int i = 0; i < dof_; ++i) {
      const double limit = std::abs(hardware_.torque_limit[i]);
      if (clamped_[i] > limit || clamped_[i] < -limit) {
        clamped_[i] = clamped_[i] > 0.0 ? limit : -limit;
        ++clamps_;
      }
    }
  if (fault_flags_) clamped_.setZero();
  const RobotStatus status = arm_->write(clamped_);
  if (!status.ok() && fault_ == LinkFaultCode::None) {
    set_fault(state_flags::kFaultOther, LinkFaultCode::Internal);
    log("robot " + std::to_string(robot_id_) + ": arm failed at step " + std::to_string(step_) +
        ": " + status.message + ": arm stopped (zero torque)");
  }
  ++step_;
  encode_current_state();
}

RobotServer::Incoming RobotServer::classify(std::size_t size, const UdpAddress& from,
                                            bool free_run) {
  std::uint64_t session = session_id_;
  LinkDecodeResult result = LinkDecodeResult::Ok;
  if (!has_session_) {  // the first authentic command names the session
    LinkHeader header;
    result = peek_header(receive_buffer_.data(), size, mac_, header);
    session = header.session_id;
  }
  if (result == LinkDecodeResult::Ok)
    result = decode_command(receive_buffer_.data(), size, {std::uint32_t(robot_id_), session, dof_},
                            mac_, command_);
  if (result == LinkDecodeResult::Ok) result = guard_.admit(from, command_.counter);
  if (result != LinkDecodeResult::Ok) {
    guard_.refuse(from, result);
    tracker_.reject(result);
    return Incoming::Nothing;
  }
  if (!has_session_) {
    has_session_ = true;
    session_id_ = command_.session_id;
    guard_.pin(from);        // the agent: nobody else is heard or answered from now on
    encode_current_state();  // the state of step 0, now that it can carry the session
    log("robot " + std::to_string(robot_id_) + ": serving the agent at " + from.to_string());
  }
  if (command_.flags & command_flags::kStop) return Incoming::Stop;
  if (command_.flags & command_flags::kQuery) {
    ++queries_;
    return Incoming::Query;
  }
  if (free_run)
    return SequenceTracker::accepted(tracker_.arrive(command_.sequence)) ? Incoming::Step
                                                                         : Incoming::Nothing;
  const std::uint64_t step = std::uint64_t(step_);
  if (command_.sequence == step) {
    tracker_.arrive(command_.sequence);  // InOrder: the tracker expects step_
    return Incoming::Step;
  }
  if (command_.sequence > step) {
    ++ahead_;
    return Incoming::Nothing;
  }
  tracker_.arrive(command_.sequence);  // Duplicate
  return command_.sequence + 1 == step ? Incoming::Duplicate : Incoming::Nothing;
}

int RobotServer::stop_on_command(const std::string& me) {
  held_tau_.setZero();
  exit_message_ = me + ": stop command at step " + std::to_string(step_) + ": zero torque";
  log(exit_message_);
  return exit_code::kSuccess;
}

int RobotServer::run(bool free_run, const volatile std::sig_atomic_t* stop) {
  RobotStatus status = arm_->configure(period_);
  if (status.ok()) status = arm_->activate();
  if (!status.ok()) {
    exit_message_ = "robot " + std::to_string(robot_id_) + ": " + status.message;
    log(exit_message_);
    return exit_code::kFailure;
  }
  const int code = free_run ? run_free(stop) : run_lockstep(stop);
  arm_->deactivate();
  return code;
}

int RobotServer::run_lockstep(const volatile std::sig_atomic_t* stop) {
  const std::string me = "robot " + std::to_string(robot_id_);
  const double idle = 2.0 * hardware_.link_timeout;
  auto last_valid = Clock::now();
  for (;;) {
    if (stop && *stop) {
      exit_message_ = me + ": stopped by a signal at step " + std::to_string(step_);
      return exit_code::kSuccess;
    }
    const auto now = Clock::now();
    if (now - last_valid > seconds(idle)) {
      set_fault(state_flags::kFaultWatchdog, LinkFaultCode::Watchdog);
      encode_current_state();
      send_state();
      exit_message_ =
          me + ": no command from the agent for " + number(idle) + " s: arm stopped (zero torque)";
      log(exit_message_);
      return exit_code::kStoppedByOther;
    }
    UdpAddress from;
    const auto wait = std::min<Clock::duration>(kPoll, last_valid + seconds(idle) - now);
    const UdpResult got =
        endpoint_.receive(receive_buffer_.data(), receive_buffer_.size(), wait, &from);
    if (got.status == UdpStatus::Timeout) continue;
    ++datagrams_;
    if (got.status == UdpStatus::Truncated) {
      guard_.refuse(from, LinkDecodeResult::TooLong);
      tracker_.reject(LinkDecodeResult::TooLong);
      continue;
    }
    if (got.status == UdpStatus::Error) {
      exit_message_ = me + ": receive failed: " + got.message();
      log(exit_message_);
      return exit_code::kFailure;
    }
    switch (classify(got.size, from, false)) {
      case Incoming::Step:
        last_valid = Clock::now();
        advance(command_.tau);
        send_state();
        break;
      case Incoming::Duplicate:
      case Incoming::Query:
        last_valid = Clock::now();
        ++resent_;
        send_state();
        break;
      case Incoming::Stop:
        return stop_on_command(me);
      case Incoming::Nothing:
        break;
    }
  }
}

int RobotServer::run_free(const volatile std::sig_atomic_t* stop) {
  const std::string me = "robot " + std::to_string(robot_id_);
  const double idle = 2.0 * hardware_.link_timeout;
  auto last_heard = Clock::now();  // a query before the start counts as a sign of life
  // Wait for the agent's first torque command: the session to adopt, the peer to stream to,
  // and the instant the robot's clock starts (the agent's first control cycle). Queries before
  // it (the agent activating, then keeping the link alive until the run's start instant) are
  // answered with the state of step 0.
  bool clock_started = false;
  while (!clock_started) {
    if (stop && *stop) {
      exit_message_ = me + ": stopped by a signal before the first command";
      return exit_code::kSuccess;
    }
    const auto now = Clock::now();
    if (now - last_heard > seconds(idle)) {
      exit_message_ =
          me + ": no command from the agent for " + number(idle) + " s: arm stopped (zero torque)";
      log(exit_message_);
      return exit_code::kStoppedByOther;
    }
    UdpAddress from;
    const UdpResult got =
        endpoint_.receive(receive_buffer_.data(), receive_buffer_.size(), kPoll, &from);
    if (got.status == UdpStatus::Timeout) continue;
    ++datagrams_;
    if (got.status != UdpStatus::Ok) {
      if (got.status == UdpStatus::Truncated) {
        guard_.refuse(from, LinkDecodeResult::TooLong);
        tracker_.reject(LinkDecodeResult::TooLong);
      }
      continue;
    }
    const Incoming in = classify(got.size, from, true);
    if (in == Incoming::Stop) {
      exit_message_ = me + ": stop command before the first step";
      return exit_code::kSuccess;
    }
    if (in == Incoming::Query) {
      last_heard = Clock::now();
      ++resent_;
      send_state();
    }
    if (in == Incoming::Step) {
      held_tau_ = command_.tau;
      clock_started = true;
    }
  }

  const auto period = seconds(period_);
  auto next_tick = Clock::now() + period;
  int periods_without = 0;
  int periods_after_fault = 0;
  bool fresh = false;
  for (;;) {
    if (stop && *stop) {
      exit_message_ = me + ": stopped by a signal at step " + std::to_string(step_);
      return exit_code::kSuccess;
    }
    // Take commands until the tick.
    for (;;) {
      const auto now = Clock::now();
      if (now >= next_tick) break;
      UdpAddress from;
      const UdpResult got =
          endpoint_.receive(receive_buffer_.data(), receive_buffer_.size(), next_tick - now, &from);
      if (got.status == UdpStatus::Timeout) continue;
      ++datagrams_;
      if (got.status == UdpStatus::Truncated) {
        guard_.refuse(from, LinkDecodeResult::TooLong);
        tracker_.reject(LinkDecodeResult::TooLong);
      }
      if (got.status != UdpStatus::Ok) continue;
      switch (classify(got.size, from, true)) {
        case Incoming::Step:
          if (!fault_flags_) held_tau_ = command_.tau;
          // Command k belongs to the period [t_k, t_k+1); one that arrives after the tick that
          // ended it is applied, but late.
          if (command_.sequence < std::uint64_t(step_)) ++late_commands_;
          fresh = true;
          break;
        case Incoming::Query:
        case Incoming::Duplicate:
          fresh = true;
          break;
        case Incoming::Stop:
          return stop_on_command(me);
        case Incoming::Nothing:
          break;
      }
    }
    // The tick: watchdog, then one period with the held torque.
    periods_without = fresh ? 0 : periods_without + 1;
    fresh = false;
    if (!(fault_flags_ & state_flags::kFaultWatchdog) &&
        periods_without >= hardware_.watchdog_periods) {
      set_fault(state_flags::kFaultWatchdog, LinkFaultCode::Watchdog);
      ++watchdog_trips_;
      log(me + ": no command for " + std::to_string(periods_without) +
          " periods: arm stopped (zero torque)");
    }
    advance(held_tau_);
    send_state();
    if (fault_flags_ && ++periods_after_fault > kPeriodsAfterFault) {
      exit_message_ = me + ": stopped by its watchdog at step " + std::to_string(step_);
      return exit_code::kStoppedByOther;
    }
    next_tick += period;
    const auto now = Clock::now();
    if (now - next_tick > 10 * period) next_tick = now + period;  // overrun: resynchronise
  }
}

std::string RobotServer::counters_json() const {
  const LinkCounters& c = tracker_.counters();
  nlohmann::json by_reason = nlohmann::json::object();
  for (int r = 1; r < kLinkDecodeResultCount; ++r)
    by_reason[to_string(LinkDecodeResult(r))] = c.rejected_by_reason[std::size_t(r)];
  nlohmann::json j;
  j["robot"] = robot_id_;
  j["session_id"] = session_id_;
  j["steps"] = step_;
  j["received"] = datagrams_;
  j["accepted"] = c.accepted;
  j["rejected"] = c.rejected + ahead_;
  j["rejected_by_reason"] = by_reason;
  j["duplicated"] = c.duplicated;
  j["late"] = c.late;
  j["lost"] = c.lost;
  j["gaps"] = c.gaps;
  j["ahead"] = ahead_;
  j["late_commands"] = late_commands_;
  j["watchdog_trips"] = watchdog_trips_;
  if (!host_note_.empty()) j["host"] = host_note_;
  j["queries"] = queries_;
  j["clamps"] = clamps_;
  j["states_sent"] = states_sent_;
  j["states_resent"] = resent_;
  j["fault"] = to_string(fault_);
  if (guard_.pinned()) j["agent"] = guard_.peer().to_string();
  nlohmann::json refused = nlohmann::json::array();
  for (const LinkRefusal& r : guard_.refusals())
    refused.push_back({{"from", r.from.ip == 0 ? std::string("other senders") : r.from.to_string()},
                       {"reason", to_string(r.reason)},
                       {"count", r.count}});
  j["refused"] = refused;
  j["warnings"] = guard_.warnings();
  j["exit"] = exit_message_;
  return j.dump(2);
}

}  // namespace consensus::robot
