// consensus-agent: one robot as its own process. The method is the core's Agent, unchanged;
// the process library (consensus/process) steps it in lockstep or paces it in real time over a
// transport, and this file gives it the DDS one, its plant and the process's host settings.
#include "agent_process.hpp"

#include <unistd.h>

#include <algorithm>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "consensus/error/error.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/method/agent.hpp"
#include "consensus/method/robot_backends.hpp"
#include "consensus/plant/link_robot.hpp"
#include "consensus/process/pacer.hpp"
#include "consensus/process/stepper.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/run/connection.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/timeouts.hpp"
#include "consensus/run/window.hpp"
#include "dds_transport.hpp"

namespace consensus::run {

namespace {

/// The robot's Agent: continuous, or sampled-data through its backend (a link robot is the
/// robot side at `address`, or at the scenario's hardware.address).
/// In real time a link robot runs on its own clock (LinkRobot::set_free_run).
/// The link key comes over the launcher's pipe (`key_fd`) with the address it gives, or from
/// the scenario's hardware.key_file for a driver started by hand (docs/hardware.md, "Threat
/// model and keys").
method::Agent make_agent(const method::RobotSetup& robot, const std::string& address, int key_fd,
                         plant::LinkRobot*& link, bool realtime) {
  if (robot.control.mode == method::ControlMode::Continuous) return method::Agent(robot);
  if (robot.hardware.backend != plant::PlantBackend::Link)
    return method::Agent(robot, method::make_simulated_robot(robot));
  const std::string where = address.empty() ? robot.hardware.address : address;
  const std::optional<plant::UdpAddress> peer = plant::UdpAddress::parse_endpoint(where);
  // Errors about this robot (its context), so that run_agent names it once.
  const error::Context about{robot.id, {}, {}};
  if (!peer)
    throw error::Error(error::Kind::Failure,
                       "backend link but no robot address (IP:PORT), got '" + where + "'", about);
  if (key_fd < 0 && robot.hardware.key_file.empty())
    throw error::Error(error::Kind::Failure,
                       "no link key for the robot at " + where +
                           " (hardware.key_file, or --link-key-fd from the launcher)",
                       about);
  const plant::LinkKey key =
      key_fd >= 0 ? plant::read_link_key_fd(key_fd, "--link-key-fd " + std::to_string(key_fd))
                  : plant::read_link_key_file(robot.hardware.key_file);
  auto robot_side = std::make_unique<plant::LinkRobot>(robot.id, robot.dof(), *peer, key,
                                                       robot.hardware.link_timeout);
  robot_side->set_free_run(realtime);
  link = robot_side.get();  // the Agent owns it; the process reads its counters at the end
  return method::Agent(robot, std::move(robot_side));
}

/// Writes a failure's reason, one line, to the launcher's --report-fd pipe (if any): the run's
/// summary then names this agent's own cause, not how its exit looked from outside.
void tell_launcher(int fd, const std::string& reason) {
  if (fd < 0 || reason.empty()) return;
  std::string line = reason;
  std::replace(line.begin(), line.end(), '\n', ' ');
  line += '\n';
  [[maybe_unused]] const ssize_t written = ::write(fd, line.data(), line.size());
}

/// The robot's run: its Agent, its DDS transport, and what steps (lockstep) or paces (real
/// time) the one over the other.
int run_robot(const AgentOptions& options, const scenario::Scenario& scenario,
              const realtime::HostGrant& host) {
  const method::RobotSetup robot = scenario::resolve_robot(scenario, options.robot);
  plant::LinkRobot* link = nullptr;
  method::Agent agent =
      make_agent(robot, options.robot_address, options.link_key_fd, link, options.realtime);
  const std::int64_t window = resolve_window(scenario, options.window);
  DdsTransport transport(options.connection, scenario, options.robot, agent.dof(), window);
  process::RunSettings settings;
  settings.out_dir = options.out_dir;
  settings.window = window;
  settings.timeouts = options.timeouts;
  settings.secure = transport.secure();
  settings.parent_pid = options.parent_pid;
  process::HostTimebase host_time(
      realtime::ReferenceTime(options.clock_offset_ns, options.clock_uncertainty_ns));
  const process::Outcome outcome =
      options.realtime
          ? process::Pacer(scenario, options.robot, agent, link, transport, settings, host_time,
                           host)
                .run()
          : process::Stepper(scenario, options.robot, agent, link, transport, settings).run();
  tell_launcher(options.report_fd, outcome.failure);  // names the robot (Outcome)
  return outcome.exit_code;
}

}  // namespace

int run_agent(const AgentOptions& options) {
  install_stop_signals();
  keep_freed_memory();
  if (!follow_parent(options.parent_pid)) {
    log_line("consensus-agent: robot " + std::to_string(options.robot) + ": the launcher (pid " +
             std::to_string(options.parent_pid) + ") is gone");
    return exit_code::kInterrupted;
  }
  const std::optional<scenario::Scenario> scenario =
      load_scenario_or_log(options.scenario_file, "consensus-agent", options.max_steps);
  if (!scenario) return exit_code::kBadInput;
  try {
    scenario->robot_index(options.robot);
  } catch (const std::exception& e) {
    log_line(std::string("consensus-agent: ") + e.what());
    return exit_code::kBadInput;
  }
  realtime::HostGrant host;
  if (options.realtime) {
    realtime::HostRequest request;
    request.cpu = options.cpu;
    // Before any thread exists: Cyclone's threads inherit the policy. Refusals are said once
    // per run, by the launcher.
    host = realtime::apply_host_settings(request);
  } else {
    use_batch_scheduling();  // before Cyclone's threads exist, so that they inherit it
  }
  try {
    return run_robot(options, *scenario, host);
  } catch (const std::exception& e) {
    const std::string reason = error::naming_robot(e, options.robot);
    log_line("consensus-agent: " + reason);
    tell_launcher(options.report_fd, reason);
    return error::exit_status_of(e);
  }
}

}  // namespace consensus::run
