#pragma once
// consensus-clock: the lockstep clock master; returns the process exit code (consensus::exit_code).
#include <chrono>
#include <cstdint>
#include <string>

#include "consensus/run/connection.hpp"
#include "consensus/run/timeouts.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::clock {

struct ClockOptions {
  std::int64_t max_steps = scenario::kDefaultMaxSteps;  ///< --max-steps
  std::string scenario_file;
  run::Connection connection;
  std::int64_t window = 0;
  run::Timeouts timeouts;
  bool quiet = false;   ///< no progress lines
  long parent_pid = 0;  ///< consensus-launch's pid: exit when it dies (0: started by hand)
  int report_fd = -1;   ///< the reason a run stopped early goes here too (the launcher's pipe)
  /// Real time: grant the whole run at once with a common start instant this long after
  /// admission, then only monitor (docs/hardware.md, "Real-time mode").
  bool realtime = false;
  double start_lead = std::chrono::duration<double>(run::kDefaultStartLead).count();  ///< [s]
  bool per_robot = false;  ///< real time: a progress line per robot too
};
int run_clock(const ClockOptions& options);

}  // namespace consensus::clock
