// consensus-clock: the clock master of a distributed run. The supervision (admission, grants,
// heartbeats, the stop) is consensus/clock's Supervisor; this file gives it the DDS transport
// and the process's settings.
#include "clock_master.hpp"

#include <unistd.h>

#include <iostream>
#include <optional>
#include <stdexcept>

#include "consensus/clock/supervisor.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/process.hpp"
#include "dds_clock_transport.hpp"

namespace consensus::clock {

using run::follow_parent;
using run::install_stop_signals;
using run::keep_freed_memory;
using run::load_scenario_or_log;
using run::log_line;
using run::parent_alive;
using run::resolve_window;
using run::run_tag;
using run::scaled_silence_limit;
using run::seconds_text;
using run::stop_requested;

namespace {

/// When this process started (static initialisation, before main and before DDS): the launcher
/// starts the clock first, so "robots ready after" counts from the run's spawn.
const std::chrono::steady_clock::time_point process_started = std::chrono::steady_clock::now();

int supervise(const ClockOptions& options, const scenario::Scenario& scenario) {
  DdsClockTransport transport(options.connection, scenario);
  clock::SupervisorSettings settings;
  settings.window = resolve_window(scenario, options.window);
  settings.timeouts = options.timeouts;
  settings.silence_limit =
      std::max(options.timeouts.silence, scaled_silence_limit(int(scenario.robots.size())));
  settings.quiet = options.quiet;
  settings.realtime = options.realtime;
  settings.start_lead = options.start_lead;
  settings.per_robot = options.per_robot;
  settings.parent_pid = options.parent_pid;
  settings.process_started = process_started;
  settings.report_reason = [fd = options.report_fd](const std::string& reason) {
    if (fd < 0) return;
    const std::string line = reason + "\n";
    if (::write(fd, line.data(), line.size()) < 0) {
      // the launcher is gone or not listening: the reason is in the log anyway
    }
  };
  clock::Supervisor supervisor(scenario, transport, settings, std::cout);
  const clock::RunEnd end = supervisor.run();
  if (end.reason == clock::StopReason::Horizon) {
    std::cout << "clock: run complete: " << end.text << std::endl;
    return exit_code::kSuccess;
  }
  log_line("consensus-clock: run stopped: " + end.text);
  return end.reason == clock::StopReason::Interrupted ? exit_code::kInterrupted
                                                      : exit_code::kFailure;
}

}  // namespace

int run_clock(const ClockOptions& options) {
  install_stop_signals();
  keep_freed_memory();
  if (!follow_parent(options.parent_pid)) {
    log_line("consensus-clock: the launcher (pid " + std::to_string(options.parent_pid) +
             ") is gone");
    return exit_code::kInterrupted;
  }
  const std::optional<scenario::Scenario> scenario =
      load_scenario_or_log(options.scenario_file, "consensus-clock", options.max_steps);
  if (!scenario) return exit_code::kBadInput;
  if (options.realtime)  // its leases and acks must not starve behind the FIFO agents
    realtime::apply_host_settings({});
  try {
    return supervise(options, *scenario);
  } catch (const std::exception& e) {
    log_line(std::string("consensus-clock: ") + e.what());
    return exit_code::kFailure;
  }
}

}  // namespace consensus::clock
