#pragma once
// What a launch decides before anything starts, as plain code over data: which processes run
// on this host, the run's identity, timeouts and DDS configuration, and each process's command
// line and config file (docs/architecture.md, "Run isolation and the DDS configuration"). No
// key material is ever on a command line: keys go over inherited pipes (docs/hardware.md,
// "Threat model and keys"). launcher.cpp carries the plan out.
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "consensus/dds/config.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/timeouts.hpp"
#include "consensus/scenario/scenario.hpp"
#include "launcher.hpp"

namespace consensus::launcher {

/// The descriptor consensus-clock writes the reason of a failed run to (--report-fd), and an
/// agent its own (the same number in another process).
inline constexpr int kReportFd = 3;
/// The descriptors a link key arrives on (consensus-robot --key-fd, consensus-agent
/// --link-key-fd) and consensus-robot reports its bound port on (--port-fd): pipes from and to
/// the launcher alone, nothing on a command line or in a folder anyone else could read or plant.
inline constexpr int kLinkKeyFd = 4;
inline constexpr int kRobotPortFd = 5;

/// What the launch decided about this host's part of the run.
struct RunPlan {
  bool multi_host = false;
  std::vector<int> robots;  ///< the ids of this host's robots, in scenario order
  bool runs_clock = false;
  std::uint64_t run_id = 0;
  std::uint32_t domain_id = 0;
  run::Timeouts timeouts;  ///< the options' timeouts, the defaults scaled with the robots
  /// The run's dds.xml base; each process's own config adds its port and peers.
  dds::NetworkConfig network;
  bool secure = false;
  std::string security_dir;  ///< "" = a new CA for this run (local runs only)
};

/// Why nothing is started: the exit status and the message.
struct PlanRefusal {
  int exit_code = 0;
  std::string message;
};

/// The run's plan for this host, or why it is refused. `random_run_id` (odd, from a random
/// source) is the run id of a local run given none.
std::variant<RunPlan, PlanRefusal> plan_run(const LaunchOptions& options,
                                            const scenario::Scenario& scenario,
                                            std::uint64_t random_run_id);

/// Where the planned processes come from and write to.
struct ProcessContext {
  std::string program_dir;  ///< consensus-clock, -agent and -robot sit here
  std::string run_dir;      ///< the run folder (or its staging folder) files go to now
  long parent_pid = 0;      ///< the launcher's pid (--parent-pid)
  long cpu_count = 1;       ///< online CPUs (--pin-cpus)
  run::ProcessPorts ports;  ///< where the run's processes listen
};

/// One process to start, in start order.
struct PlannedProcess {
  enum class Kind { Clock, RobotStandIn, Agent };
  Kind kind = Kind::Agent;
  int robot_id = 0;  ///< 0 for the clock
  std::string name;  ///< "clock", "consensus-robot 3", "robot 3"
  std::vector<std::string> argv;
  std::string config_file;  ///< its Cyclone config, "" for a consensus-robot
  std::string config_text;
  bool report_pipe = false;    ///< --report-fd kReportFd: the launcher reads why it failed
  bool link_key_pipe = false;  ///< kLinkKeyFd: the robot's link key, written by the launcher
  bool port_pipe = false;      ///< kRobotPortFd: a consensus-robot reports its port there
  /// The argument that is the address of robot `robot_id`'s consensus-robot: known only
  /// once it reported its port ("127.0.0.1:<port>").
  std::optional<std::size_t> robot_address_argument;
};

/// The clock (if it runs here), a consensus-robot for each link robot without an address
/// (started first: its port is what the agent needs), and one agent per robot of this host.
std::vector<PlannedProcess> plan_processes(const LaunchOptions& options,
                                           const scenario::Scenario& scenario, const RunPlan& plan,
                                           const ProcessContext& context);

}  // namespace consensus::launcher
