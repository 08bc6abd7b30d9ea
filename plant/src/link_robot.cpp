#include "consensus/plant/link_robot.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>

#include "consensus/realtime/realtime.hpp"

namespace consensus::plant {

namespace {

using Clock = std::chrono::steady_clock;
/// A lost command or state is retransmitted after this long (the robot's answer to a duplicate
/// is idempotent).
constexpr std::chrono::milliseconds kRetransmit{100};
constexpr char kWho[] = "link robot";

std::uint64_t random_session_id() {
  std::random_device device;
  std::uint64_t id = (std::uint64_t(device()) << 32) ^ std::uint64_t(device()) ^
                     std::uint64_t(Clock::now().time_since_epoch().count());
  return id == 0 ? 1 : id;
}

std::string seconds_text(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", s);
  return text;
}

}  // namespace

LinkRobot::LinkRobot(int robot_id, int dof, UdpAddress robot_address, const LinkKey& key,
                     double link_timeout)
    : robot_id_(robot_id),
      dof_(dof),
      robot_(robot_address),
      link_timeout_(link_timeout),
      session_id_(random_session_id()),
      mac_(key),
      guard_("the agent of robot " + std::to_string(robot_id)) {
  if (dof < 1 || dof > kLinkMaxDof)
    throw std::invalid_argument("LinkRobot: dof must be in 1.." + std::to_string(kLinkMaxDof) +
                                ", got " + std::to_string(dof));
  if (!(std::isfinite(link_timeout) && link_timeout > 0.0))
    throw std::invalid_argument("LinkRobot: link_timeout must be finite and > 0, got " +
                                std::to_string(link_timeout));
  if (robot_id < 0) throw std::invalid_argument("LinkRobot: negative robot id");
  latest_.q.setZero(dof);
  latest_.v.setZero(dof);
  incoming_.q.setZero(dof);
  incoming_.v.setZero(dof);
  command_.robot_id = std::uint32_t(robot_id);
  command_.session_id = session_id_;
  command_.tau.setZero(dof);
  guard_.pin(robot_address);  // states come from the robot's address, or are refused
}

std::size_t LinkRobot::encode_next_command() noexcept {
  command_.counter = ++counter_;
  command_fresh_ = true;
  return encode_command(command_, mac_, command_buffer_.data(), command_buffer_.size());
}

UdpResult LinkRobot::send_command() noexcept {
  // Sent before (a retransmission): a new counter and MAC, or the robot takes it for a replay.
  if (!command_fresh_ && !restamp(command_buffer_.data(), command_size_, ++counter_, mac_))
    return {UdpStatus::Error, 0, EINVAL};
  command_fresh_ = false;
  return endpoint_->send_to(robot_, command_buffer_.data(), command_size_);
}

std::string LinkRobot::describe() const { return robot_.to_string(); }

UdpAddress LinkRobot::local_address() const {
  return endpoint_ ? endpoint_->local() : UdpAddress{};
}

RobotStatus LinkRobot::fail(RobotStatusCode code, std::string message) noexcept {
  return lifecycle_.fail(RobotStatus::failure(code, std::move(message)));
}

RobotStatus LinkRobot::configure(double period) {
  if (RobotStatus refused = lifecycle_.check_configure(kWho, period); !refused.ok()) return refused;
  try {
    endpoint_ = std::make_unique<UdpEndpoint>(UdpAddress::loopback(0));
  } catch (const std::exception& e) {
    return RobotStatus::failure(
        RobotStatusCode::Failed,
        std::string("link robot: cannot bind the agent's socket: ") + e.what());
  }
  period_ = period;
  lifecycle_.configured_ok();
  return RobotStatus::success();
}

RobotStatus LinkRobot::activate() {
  if (lifecycle_.active()) return RobotStatus::success();
  // Also from Failed: activate() queries the robot anew.
  if (RobotStatus refused = lifecycle_.reactivate(kWho); !refused.ok()) return refused;
  tracker_.reset(0);
  latest_.sequence = 0;
  command_.sequence = 0;
  command_.flags = command_flags::kQuery;
  command_.tau.setZero();
  command_size_ = encode_next_command();
  return exchange(0);
}

RobotStatus LinkRobot::deactivate() {
  if (!lifecycle_.configured() || !endpoint_) return RobotStatus::success();
  command_.sequence = latest_.sequence;
  command_.flags = command_flags::kStop;
  command_.tau.setZero();
  command_size_ = encode_next_command();
  const UdpResult sent = send_command();
  ++commands_sent_;
  lifecycle_.stop();
  if (!sent.ok())
    return RobotStatus::failure(RobotStatusCode::Failed,
                                "link robot: cannot send the stop command: " + sent.message());
  return RobotStatus::success();
}

RobotStatus LinkRobot::read(JointMeasurement& measurement) noexcept {
  if (RobotStatus refused = lifecycle_.check_cycle("link robot: read() while not active");
      !refused.ok())
    return refused;
  if (free_run_ && latest_.sequence < awaiting_)
    if (RobotStatus waited = await_state(); !waited.ok()) return waited;
  measurement.sequence = std::int64_t(latest_.sequence);
  measurement.stamp = latest_.stamp;
  measurement.q = latest_.q;
  measurement.v = latest_.v;
  return RobotStatus::success();
}

RobotStatus LinkRobot::write(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept {
  if (RobotStatus refused = lifecycle_.check_cycle("link robot: write() while not active");
      !refused.ok())
    return refused;
  if (tau.size() != dof_)
    return RobotStatus::failure(RobotStatusCode::Rejected,
                                "link robot: tau of size " + std::to_string(tau.size()) +
                                    " for a " + std::to_string(dof_) + "-joint arm");
  if (!tau.allFinite())
    return RobotStatus::failure(RobotStatusCode::Rejected, "link robot: non-finite tau");
  command_.sequence = latest_.sequence;
  command_.flags = 0;
  command_.tau = tau;
  command_size_ = encode_next_command();
  if (!free_run_) return exchange(latest_.sequence + 1);
  if (command_size_ == 0)
    return fail(RobotStatusCode::Failed, "link robot: cannot encode the command");
  const UdpResult sent = send_command();
  command_sent_ns_ = realtime::monotonic_ns();
  if (sent.status == UdpStatus::Error)
    return fail(RobotStatusCode::Failed, "link robot: cannot send the command: " + sent.message());
  ++commands_sent_;
  awaiting_ = latest_.sequence + 1;
  return RobotStatus::success();
}

RobotStatus LinkRobot::keep_alive() noexcept {
  if (RobotStatus refused = lifecycle_.check_cycle("link robot: keep_alive() while not active");
      !refused.ok())
    return refused;
  command_.sequence = latest_.sequence;
  command_.flags = command_flags::kQuery;
  command_.tau.setZero();
  command_size_ = encode_next_command();
  return exchange(latest_.sequence);
}

LinkRobot::Taken LinkRobot::take_state(std::size_t size, const UdpAddress& from,
                                       std::uint64_t min_sequence) noexcept {
  const LinkExpectation expect{std::uint32_t(robot_id_), session_id_, dof_};
  LinkDecodeResult decoded = decode_state(receive_buffer_.data(), size, expect, mac_, incoming_);
  if (decoded == LinkDecodeResult::Ok) decoded = guard_.admit(from, incoming_.counter);
  if (decoded != LinkDecodeResult::Ok) {
    guard_.refuse(from, decoded);
    tracker_.reject(decoded);
    return Taken::Ignored;
  }
  tracker_.arrive(incoming_.sequence);
  if (incoming_.sequence < min_sequence) return Taken::Ignored;  // duplicate or late
  std::swap(latest_, incoming_);
  state_arrival_ns_ = realtime::monotonic_ns();
  return latest_.flags & state_flags::kAnyFault ? Taken::Faulted : Taken::Accepted;
}

LinkRobot::Taken LinkRobot::receive_state(Clock::duration wait, std::uint64_t min_sequence,
                                          RobotStatus& failure) noexcept {
  UdpAddress from;
  const UdpResult got =
      endpoint_->receive(receive_buffer_.data(), receive_buffer_.size(), wait, &from);
  if (got.status == UdpStatus::Timeout) return Taken::Ignored;
  if (got.status == UdpStatus::Truncated) {
    guard_.refuse(from, LinkDecodeResult::TooLong);
    tracker_.reject(LinkDecodeResult::TooLong);
    return Taken::Ignored;
  }
  if (got.status == UdpStatus::Error) {
    failure = fail(RobotStatusCode::Failed, "link robot: receiving a state: " + got.message());
    return Taken::SocketFailed;
  }
  return take_state(got.size, from, min_sequence);
}

RobotStatus LinkRobot::await_state() noexcept {
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(link_timeout_));
  for (;;) {
    const auto now = Clock::now();
    if (now >= deadline)
      return fail(RobotStatusCode::Timeout,
                  "sent no state for " + seconds_text(link_timeout_) + " s");
    RobotStatus failure = RobotStatus::success();
    switch (receive_state(deadline - now, awaiting_, failure)) {
      case Taken::Ignored:
        continue;
      case Taken::SocketFailed:
        return failure;
      case Taken::Faulted:
        return fail(RobotStatusCode::Fault,
                    std::string("stopped the arm: ") + to_string(latest_.fault));
      case Taken::Accepted:
        if (latest_.sequence != awaiting_)
          return fail(RobotStatusCode::Failed, "the states of steps " + std::to_string(awaiting_) +
                                                   ".." + std::to_string(latest_.sequence - 1) +
                                                   " never arrived");
        return RobotStatus::success();
    }
  }
}

RobotStatus LinkRobot::exchange(std::uint64_t min_sequence) noexcept {
  if (command_size_ == 0)
    return fail(RobotStatusCode::Failed, "link robot: cannot encode the command");
  const auto start = Clock::now();
  const auto deadline = start + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double>(link_timeout_));
  auto next_send = start;
  bool first = true;
  for (;;) {
    auto now = Clock::now();
    if (now >= next_send) {
      const UdpResult sent = send_command();  // a retransmission too: a new counter
      if (sent.status == UdpStatus::Error)
        return fail(RobotStatusCode::Failed,
                    "link robot: cannot send the command: " + sent.message());
      ++commands_sent_;
      if (!first) ++retransmissions_;
      first = false;
      next_send = now + kRetransmit;
    }
    if (now >= deadline)
      return fail(RobotStatusCode::Timeout,
                  "sent no state for " + seconds_text(link_timeout_) + " s");
    const auto wait = std::min(next_send, deadline) - now;
    // An older State answers a retransmission: counted (duplicate or late) and ignored.
    RobotStatus failure = RobotStatus::success();
    const Taken taken = receive_state(wait, min_sequence, failure);
    if (taken == Taken::Ignored) continue;
    if (taken == Taken::SocketFailed) return failure;
    if (taken == Taken::Faulted)
      return fail(RobotStatusCode::Fault,
                  std::string("stopped the arm: ") + to_string(latest_.fault));
    return RobotStatus::success();
  }
}

}  // namespace consensus::plant
