#pragma once
// The agent's side of the "link" backend: a RobotInterface whose arm lives in another process
// (consensus-robot, or a controller box behind a bridge), reached over loopback UDP with the
// link protocol's lockstep cycle (docs/hardware.md, "Cycle"):
//
//   activate():  Command seq 0 + kQuery  ->  State seq 0        (retransmitted every 100 ms)
//   write(tau):  Command seq k (tau)     ->  State seq k + 1    (retransmitted every 100 ms)
//   deactivate(): Command + kStop        (no answer awaited)
//
// The robot answers a duplicate of its last applied command by re-sending its last state
// without advancing, so a retransmission is idempotent and the link is deterministic. A State
// carrying a fault flag ends the cycle with Fault; no State within link_timeout wall seconds
// gives Timeout naming the robot and its address. Rejected datagrams are counted and ignored.
//
// Every datagram is authenticated with the run's link key of this robot (link_key.hpp): a
// State without a valid MAC, from another address than the robot's, or replaying a counter is
// refused and counted by sender and reason (LinkGuard), never taken.
#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "consensus/plant/link_guard.hpp"
#include "consensus/plant/link_key.hpp"
#include "consensus/plant/link_protocol.hpp"
#include "consensus/plant/robot_interface.hpp"
#include "consensus/plant/robot_lifecycle.hpp"
#include "consensus/plant/udp_link.hpp"

namespace consensus::plant {

class LinkRobot final : public RobotInterface {
 public:
  /// `robot_address` is the robot's 127.0.0.1:PORT; `key` the link key shared with it;
  /// `link_timeout` [s] the wall time after which a silent robot is taken for dead. Throws
  /// std::invalid_argument for dof outside 1..kLinkMaxDof or a link_timeout that is not finite
  /// and positive. No socket yet.
  LinkRobot(int robot_id, int dof, UdpAddress robot_address, const LinkKey& key,
            double link_timeout);

  int dof() const override { return dof_; }
  const char* backend() const override { return "link"; }

  /// Binds the agent's socket (127.0.0.1, an ephemeral port); Failed when binding fails,
  /// Rejected for a bad period or while active.
  RobotStatus configure(double period) override;
  /// Queries the robot for its state of step 0 (Timeout when it does not answer).
  RobotStatus activate() override;
  /// Sends the stop command (zero torque; consensus-robot exits).
  RobotStatus deactivate() override;

  /// The newest accepted State; the latched Fault/Timeout once the cycle failed.
  RobotStatus read(JointMeasurement& measurement) noexcept override;
  /// Sends Command k with tau and waits for State k + 1.
  RobotStatus write(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept override;

  /// Real time: the robot runs on its own clock (consensus-robot --free-run) and streams a
  /// State every period. write() then only sends Command k (no wait, no retransmission: a
  /// late torque is worse than none), and the next read() waits for State k + 1, up to
  /// link_timeout: the robot's state stream paces the agent, as a device clock does. Set
  /// before activate().
  void set_free_run(bool free_run) { free_run_ = free_run; }
  /// Free run, before the first command: a query that tells the robot the agent is alive.
  RobotStatus keep_alive() noexcept;
  /// The robot's address ("127.0.0.1:7400"): its failures read "robot N (127.0.0.1:7400): ...".
  std::string describe() const override;
  /// CLOCK_MONOTONIC [ns] at which the newest State arrived, and the last command was sent.
  std::int64_t state_arrival_ns() const { return state_arrival_ns_; }
  std::int64_t command_sent_ns() const { return command_sent_ns_; }

  /// The states this side received (rejections by reason, duplicates, ...).
  const LinkCounters& counters() const { return tracker_.counters(); }
  /// The refused datagrams by sender and reason.
  const LinkGuard& guard() const { return guard_; }
  /// This run's session id (random, nonzero), carried by every command.
  std::uint64_t session_id() const { return session_id_; }
  const UdpAddress& robot_address() const { return robot_; }
  /// The agent's bound address (valid after configure()).
  UdpAddress local_address() const;
  /// Commands sent, retransmissions included.
  std::uint64_t commands_sent() const { return commands_sent_; }
  std::uint64_t retransmissions() const { return retransmissions_; }

 private:
  /// Sends command_[0, command_size_) and waits for a State with sequence >= min_sequence,
  /// retransmitting every kRetransmit, up to link_timeout.
  RobotStatus exchange(std::uint64_t min_sequence) noexcept;
  RobotStatus fail(RobotStatusCode code, std::string message) noexcept;
  /// Free run: receives States until one with sequence >= awaiting_, up to link_timeout.
  RobotStatus await_state() noexcept;
  /// Decodes a received datagram into latest_ if it is a State of at least min_sequence.
  enum class Taken { Ignored, Accepted, Faulted, SocketFailed };
  Taken take_state(std::size_t size, const UdpAddress& from, std::uint64_t min_sequence) noexcept;
  /// Encodes command_ with the next counter into command_buffer_; returns its size (0: failed).
  std::size_t encode_next_command() noexcept;
  /// Sends command_buffer_ to the robot, with a new counter and MAC if it was sent before.
  UdpResult send_command() noexcept;
  /// Waits up to `wait` for one datagram and takes it (take_state); a timeout or a truncated
  /// datagram is Ignored, a socket error SocketFailed with its fail() status in `failure`.
  Taken receive_state(std::chrono::steady_clock::duration wait, std::uint64_t min_sequence,
                      RobotStatus& failure) noexcept;

  int robot_id_;
  int dof_;
  UdpAddress robot_;
  double link_timeout_;
  std::uint64_t session_id_;
  double period_ = 0.0;
  LinkMac mac_;
  LinkGuard guard_;
  std::uint64_t counter_ = 0;   ///< the last command datagram's counter
  bool command_fresh_ = false;  ///< command_buffer_ not sent yet
  RobotLifecycle lifecycle_;
  std::unique_ptr<UdpEndpoint> endpoint_;
  SequenceTracker tracker_{0};
  LinkStatePacket latest_;     ///< newest accepted state
  LinkStatePacket incoming_;   ///< decode target
  LinkCommandPacket command_;  ///< encode source
  std::array<std::uint8_t, kLinkMaxPacketSize> command_buffer_{};
  std::size_t command_size_ = 0;
  std::array<std::uint8_t, kLinkMaxPacketSize> receive_buffer_{};
  std::uint64_t commands_sent_ = 0;
  std::uint64_t retransmissions_ = 0;
  bool free_run_ = false;
  std::uint64_t awaiting_ = 0;  ///< free run: the State the next read() needs
  std::int64_t state_arrival_ns_ = 0, command_sent_ns_ = 0;
};

}  // namespace consensus::plant
