#pragma once
// consensus-launch: plans, spawns and supervises a run; returns the process exit code
// (consensus::exit_code).
#include <chrono>
#include <cstdint>
#include <string>

#include "consensus/run/connection.hpp"
#include "consensus/run/timeouts.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::launcher {

struct LaunchOptions {
  std::int64_t max_steps = scenario::kDefaultMaxSteps;  ///< --max-steps
  std::string scenario_file;
  std::string out_dir;  ///< "" = runs/<scenario name>
  std::string host;     ///< "" = run every robot locally
  bool overwrite = false;
  std::int64_t window = 0;
  std::uint64_t run_id = 0;  ///< 0 = random (local only: a multi-host run must be given one)
  bool ignore_check = false;
  /// --dds-trace: every process writes Cyclone's discovery trace to dds-trace-<process>.log in
  /// the run folder (to check that discovery follows the graph).
  bool dds_trace = false;
  bool secure = false;              ///< --secure (or the scenario's security.enabled)
  std::string security_dir;         ///< --security-dir (or security.dir); "" = a new CA per run
  std::chrono::seconds timeout{0};  ///< whole-run wall limit; 0 = automatic
  run::Timeouts timeouts;
  /// Given on the command line; otherwise discovery and stall timeouts scale with the robots.
  bool discovery_timeout_given = false;
  bool stall_timeout_given = false;
  std::string command_line;
  /// Real time (docs/hardware.md, "Real-time mode"): agents on periodic loops from a common
  /// start instant, link robots on their own clocks.
  bool realtime = false;
  bool per_robot = false;  ///< real time: the clock's progress per robot too
  bool pin_cpus = false;   ///< real time: pin agent i to CPU i mod (number of CPUs)
  /// --ssh-config: the ssh_config file for hosts reached by ssh (ssh -F); "" = the user's.
  std::string ssh_config;
  /// A part of a run over ssh (--remote --security-stdin): this host's share of the security
  /// material follows the scenario on stdin.
  bool security_on_stdin = false;
  /// A part of a run over ssh: the launcher measured every host's clock offset and found it
  /// within what the run's delays allow, so real time over several hosts may run.
  bool clock_offsets_bounded = false;
  /// A part of a real-time run over ssh: this host's CLOCK_MONOTONIC minus the clock host's and
  /// its uncertainty [ns], as the launcher measured them; every agent here converts its times
  /// by them (realtime::ReferenceTime).
  std::int64_t clock_offset_ns = 0, clock_uncertainty_ns = 0;
  /// --live [ADDR:PORT]: serve the run over the Foxglove WebSocket protocol ("" = no live view;
  /// docs/recording.md).
  std::string live;
};
int run_launch(const LaunchOptions& options);

}  // namespace consensus::launcher
