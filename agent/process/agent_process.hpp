#pragma once
// consensus-agent: one robot of a distributed run; returns the process exit code
// (consensus::exit_code).
#include <chrono>
#include <cstdint>
#include <string>

#include "consensus/run/connection.hpp"
#include "consensus/run/timeouts.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::run {

struct AgentOptions {
  std::int64_t max_steps = scenario::kDefaultMaxSteps;  ///< --max-steps
  std::string scenario_file;
  int robot = 0;
  std::string out_dir;
  Connection connection;
  std::int64_t window = 0;
  Timeouts timeouts;
  /// Link robots: "IP:PORT" of the robot side (the launcher's consensus-robot); "" = the
  /// scenario's hardware.address.
  std::string robot_address;
  /// Link robots started by the launcher: the inherited pipe the robot's link key arrives on
  /// (-1: read hardware.key_file, a driver started by hand).
  int link_key_fd = -1;
  /// An inherited pipe this agent writes its failure reason to (-1: none), for the launcher.
  int report_fd = -1;
  long parent_pid = 0;  ///< consensus-launch's pid: exit when it dies (0: started by hand)
  /// Real time (--realtime): a periodic loop against the wall clock from the clock's start
  /// instant instead of lockstep grants (docs/hardware.md, "Real-time mode").
  bool realtime = false;
  int cpu = -1;  ///< real time: pin the process to this CPU (-1: no affinity)
  /// Real time over several hosts: this host's CLOCK_MONOTONIC minus the clock host's, as the
  /// launcher measured it, and its uncertainty [ns] (realtime::ReferenceTime; 0 on the clock's
  /// host).
  std::int64_t clock_offset_ns = 0, clock_uncertainty_ns = 0;
};
int run_agent(const AgentOptions& options);

}  // namespace consensus::run
