#pragma once
// consensus-robot's serving loop: one simulated arm behind the link protocol, standing in for a
// robot's controller box (docs/hardware.md, "Cycle").
//
// Lockstep (default): the arm advances only when Command seq k == its current step k arrives;
// it answers State seq k + 1. A duplicate of the last applied command re-sends the last state
// (idempotent retransmission); a query (kQuery) re-sends the current state; anything else is
// counted and dropped. With no valid command for 2 * link_timeout wall seconds the robot stops
// the arm and exits with a fault.
//
// Free run (--free-run): once the first valid command arrived, the arm advances every period
// on the robot's own steady clock, applying the newest command's torque and sending a State
// every period. After watchdog_periods periods without a new command it holds zero torque,
// flags kFaultWatchdog in every following State and exits non-zero a few periods later.
//
// A Command with kStop: zero torque, exit 0.
//
// Every datagram is authenticated with the run's link key of this robot (link_key.hpp). The
// robot pins the agent's address at the first authentic command; from then on a command from
// another address, with an invalid MAC, or replaying a counter is refused and counted by sender
// and reason (LinkGuard), and warned about; nothing unauthenticated moves the arm or is
// answered.
#include <array>
#include <csignal>
#include <cstdint>
#include <memory>
#include <random>
#include <string>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/plant/hardware_settings.hpp"
#include "consensus/plant/link_guard.hpp"
#include "consensus/plant/link_key.hpp"
#include "consensus/plant/link_protocol.hpp"
#include "consensus/plant/robot_interface.hpp"
#include "consensus/plant/udp_link.hpp"

namespace consensus::robot {

class RobotServer {
 public:
  /// `arm` is not yet configured; `period` [s] the control period; `endpoint` the bound
  /// socket; `key` the link key shared with the agent. Throws std::invalid_argument for a null
  /// arm or bad period.
  RobotServer(std::unique_ptr<plant::RobotInterface> arm, int robot_id, double period,
              plant::HardwareSettings hardware, plant::UdpEndpoint endpoint,
              const plant::LinkKey& key);

  /// Serves until a stop command, the watchdog, an error, or *stop becoming nonzero (a signal
  /// handler's flag; polled at least every 100 ms). Returns the exit status (base/exit_code's
  /// table): kSuccess when stopped (a stop command, or SIGINT/SIGTERM), kFailure for a socket
  /// error, kStoppedByOther when the watchdog stopped the arm (the agent went silent).
  int run(bool free_run, const volatile std::sig_atomic_t* stop);

  /// The counters as a JSON object text (received, accepted, rejected by reason, lost, late,
  /// duplicated, clamps, refused by sender and reason with their warnings, ...).
  std::string counters_json() const;
  const plant::UdpAddress& local() const { return endpoint_.local(); }

  /// Recorded in the counters as "host" (the real-time settings the host granted).
  void set_host_note(std::string note) { host_note_ = std::move(note); }

 private:
  enum class Incoming { Nothing, Step, Duplicate, Query, Stop };

  /// Decodes one datagram and classifies it (counting every rejection).
  Incoming classify(std::size_t size, const plant::UdpAddress& from, bool free_run);
  /// Clamps, applies the command's torque (or held_tau_) and advances one period.
  void advance(const Eigen::VectorXd& tau);
  /// Measures the arm (quantisation, noise) and encodes the State of the current step.
  void encode_current_state();
  void send_state();
  void set_fault(std::uint16_t flag, plant::LinkFaultCode code);
  double gaussian();
  void log(const std::string& text) const;

  int run_lockstep(const volatile std::sig_atomic_t* stop);
  /// The agent's stop command: zero torque, say so, exit status 0.
  int stop_on_command(const std::string& me);
  int run_free(const volatile std::sig_atomic_t* stop);

  std::unique_ptr<plant::RobotInterface> arm_;
  int robot_id_;
  int dof_;
  double period_;
  plant::HardwareSettings hardware_;
  plant::UdpEndpoint endpoint_;
  plant::LinkMac mac_;
  plant::LinkGuard guard_;
  std::uint64_t counter_ = 0;  ///< the last state datagram's counter
  bool state_fresh_ = false;   ///< state_buffer_ not sent yet

  bool has_session_ = false;
  std::uint64_t session_id_ = 0;
  std::int64_t step_ = 0;
  plant::SequenceTracker tracker_{0};
  std::uint16_t fault_flags_ = 0;
  plant::LinkFaultCode fault_ = plant::LinkFaultCode::None;

  Eigen::VectorXd held_tau_, clamped_;
  plant::JointMeasurement measurement_;
  plant::LinkCommandPacket command_;
  plant::LinkStatePacket state_;
  std::array<std::uint8_t, plant::kLinkMaxPacketSize> state_buffer_{};
  std::size_t state_size_ = 0;
  std::array<std::uint8_t, plant::kLinkMaxPacketSize> receive_buffer_{};
  std::mt19937_64 rng_;

  std::uint64_t datagrams_ = 0;      ///< every datagram received
  std::uint64_t queries_ = 0;        ///< valid kQuery commands (not sequenced)
  std::string host_note_;            ///< real time: the host settings granted
  std::uint64_t late_commands_ = 0;  ///< free run: commands that arrived after their period
  std::uint64_t watchdog_trips_ = 0;
  std::uint64_t ahead_ = 0;   ///< lockstep: valid commands for a step not reached yet
  std::uint64_t clamps_ = 0;  ///< joint torques clamped to torque_limit
  std::uint64_t resent_ = 0;  ///< states re-sent for duplicates and queries
  std::uint64_t states_sent_ = 0;
  std::string exit_message_;
};

}  // namespace consensus::robot
