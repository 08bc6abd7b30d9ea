#pragma once
// The sampled-data seam between an agent and the robot it drives, in the spirit of
// ros2_control's hardware interface: a lifecycle (configure with the control period, activate,
// deactivate) and a cycle of read (time-stamped measured joint positions) and write (a torque
// held until the next write). Behind it sit a simulated arm (analytic or MuJoCo physics) or a
// link to another process that owns the arm. The method code never sees this interface: the
// agent hands it only the measured positions, exactly as in the continuous reference.
//
// The cycle never throws: every call returns a RobotStatus, and a failed cycle says why in
// words that name the true cause (a silent robot, a rejected command, a fault the arm raised).
// A status, not an exception, because the cycle is a real-time loop's body (as
// ros2_control's read/write return a status): consensus-robot's serving loop latches a failure
// into the State it sends and goes on, where an exception would unwind past the arm's stop.
// The agent turns a failed status into one method::RobotFailure (consensus::error::Error) that
// names the robot; so a status never names the robot itself (describe() says where it is).
#include <Eigen/Core>
#include <cstdint>
#include <string>

namespace consensus::plant {

enum class RobotStatusCode {
  Ok,
  NotConfigured,  ///< a cycle call before configure()/activate()
  Timeout,        ///< no state within the allowed time (a silent robot)
  Fault,          ///< the robot reports a fault (its watchdog stopped the arm, a limit, ...)
  Rejected,       ///< the robot refused the command, or the state was unusable
  Failed,         ///< anything else (non-finite physics, a socket error)
};

struct RobotStatus {
  RobotStatusCode code = RobotStatusCode::Ok;
  std::string message;  ///< empty when ok
  bool ok() const { return code == RobotStatusCode::Ok; }
  static RobotStatus success() { return {}; }
  static RobotStatus failure(RobotStatusCode code, std::string message) {
    return {code, std::move(message)};
  }
};

/// One measurement: joint positions at the robot's time `stamp` (control step `sequence`).
struct JointMeasurement {
  std::int64_t sequence = -1;  ///< control step k the positions belong to
  double stamp = 0.0;          ///< [s], the robot's clock at the measurement
  Eigen::VectorXd q;           ///< [rad]
  /// Joint velocities as the robot reports them [rad/s] (drivers do; a simulator knows them).
  /// For the run's CSV and metrics only: the method never sees them (it observes velocity).
  Eigen::VectorXd v;
};

class RobotInterface {
 public:
  virtual ~RobotInterface() = default;
  virtual int dof() const = 0;
  /// "analytic", "mujoco", "link".
  virtual const char* backend() const = 0;
  /// What the agent says in brackets after the robot's name when a cycle fails ("robot 2
  /// (analytic): ..."): the backend, or where the robot is (a link robot's address).
  virtual std::string describe() const { return backend(); }

  /// Prepares the robot for control period `period` [s] (allocates, connects, builds models).
  virtual RobotStatus configure(double period) = 0;
  /// Starts the cycle: from here on read() and write() are valid.
  virtual RobotStatus activate() = 0;
  /// Ends the cycle: the robot holds zero torque (a real arm engages its brakes).
  virtual RobotStatus deactivate() = 0;

  /// The measurement of the current control step k.
  virtual RobotStatus read(JointMeasurement& measurement) noexcept = 0;
  /// Applies tau (held over [t_k, t_k+1)); in lockstep, the robot then advances to step k + 1.
  virtual RobotStatus write(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept = 0;
};

}  // namespace consensus::plant
