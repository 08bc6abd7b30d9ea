// What a launch decides before anything starts: this host's processes, the run's identity and
// DDS configuration, each process's command line (docs/architecture.md, "Run isolation and the
// DDS configuration").
#include "launch_plan.hpp"

#include <algorithm>
#include <filesystem>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/plant/hardware_settings.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/run/window.hpp"

namespace fs = std::filesystem;

namespace consensus::launcher {

using method::ControlMode;
using scenario::HostSpec;
using scenario::RobotSpec;
using scenario::Scenario;

namespace {

/// Run ids map onto DDS domains 1..kDomainSpread: inside Cyclone's 0..230 (dds::kMaxDomainId),
/// clear of the default domain 0 that other DDS programs use.
constexpr std::uint64_t kDomainSpread = 220;

/// MaxAutoParticipantIndex for `processes` processes of one run on one host. Indices are per
/// domain and host, and runs whose random domain ids collide share the range: leave room for
/// about three such runs (3 per process, 8 spare) besides tools such as ddsperf.
int participant_index_limit(int processes) {
  return std::min(dds::kMaxParticipantIndexLimit,
                  std::max(dds::participant_index_for(processes), 3 * processes + 8));
}

const HostSpec* find_host(const Scenario& scenario, const std::string& name) {
  for (const HostSpec& host : scenario.hosts)
    if (host.name == name) return &host;
  return nullptr;
}

PlanRefusal bad_input(const std::string& message) {
  return PlanRefusal{exit_code::kBadInput, "consensus-launch: " + message};
}

}  // namespace

std::variant<RunPlan, PlanRefusal> plan_run(const LaunchOptions& options, const Scenario& scenario,
                                            std::uint64_t random_run_id) {
  RunPlan plan;
  plan.multi_host = !options.host.empty();
  const HostSpec* host = nullptr;
  if (plan.multi_host && options.realtime && !options.clock_offsets_bounded)
    // The start instant and the send stamps are on the clock host's CLOCK_MONOTONIC, which
    // each host's processes reach by its measured offset: only the one-command run over ssh
    // measures and bounds the offsets (clock_offsets.hpp, docs/hardware.md "Several hosts").
    return bad_input(
        "real time over hosts started by hand is refused: several hosts need their clock "
        "offsets measured, which the one-command run over ssh does (docs/hardware.md, "
        "\"Several hosts\")");
  if (plan.multi_host) {
    host = find_host(scenario, options.host);
    if (!host) return bad_input("host '" + options.host + "' is not in the scenario's hosts");
  }
  for (const RobotSpec& robot : scenario.robots)
    if (!plan.multi_host || robot.host == options.host) plan.robots.push_back(robot.id);
  plan.runs_clock = !plan.multi_host || scenario.clock_host == options.host;
  if (plan.robots.empty() && !plan.runs_clock)
    return bad_input("nothing of scenario '" + scenario.name + "' runs on host '" + options.host +
                     "'");

  // Run identity: random for a local run (concurrent runs never meet). The hosts of a
  // multi-host run must share theirs without talking first, and a per-scenario default would
  // let two launches of one scenario meet: so the user gives one id to every host.
  plan.run_id = options.run_id;
  if (plan.run_id == 0 && plan.multi_host)
    return bad_input(
        "a multi-host run needs --run-id ID, the same on every host and new for every launch "
        "(for example --run-id $(date +%s)), so that two launches of '" +
        scenario.name + "' never meet");
  if (plan.run_id == 0) plan.run_id = random_run_id;
  plan.domain_id = std::uint32_t(1 + plan.run_id % kDomainSpread);

  plan.timeouts = options.timeouts;
  const int robot_count = int(scenario.robots.size());
  if (!options.discovery_timeout_given)
    plan.timeouts.discovery = run::scaled_default_timeout(robot_count);
  if (!options.stall_timeout_given) plan.timeouts.stall = run::scaled_default_timeout(robot_count);

  dds::NetworkConfig& network = plan.network;
  network.tag = run::run_tag(plan.run_id);
  if (plan.multi_host) {
    network.network_interface = host->address;
    network.peers.clear();
    for (const HostSpec& h : scenario.hosts) network.peers.push_back(h.address);
  } else {
    network.max_message_size = dds::kLoopbackMaxMessageSize;
    network.fragment_size = dds::kLoopbackFragmentSize;
  }
  // dds.xml is for tools that join the run. Multi-host: auto index, peers every index of
  // the hosts; local: ephemeral ports and the run's processes as peers (tool_config).
  network.max_participant_index = participant_index_limit(int(plan.robots.size()) + 1);
  network.lease_duration = run::scaled_lease_duration(robot_count);

  plan.secure = options.secure || !options.security_dir.empty() || scenario.security.enabled;
  plan.security_dir = !options.security_dir.empty() ? options.security_dir : scenario.security.dir;
  // Secure runs keep 100 ms: the key exchange after each handshake goes over reliable
  // volatile writers whose first message can precede the peer's match, and each such repair
  // waits a heartbeat (500 ms made secure start-up 2.8 s instead of 0.9 s).
  if (!plan.multi_host && !options.realtime && !plan.secure)
    network.heartbeat_interval = dds::kLocalLockstepHeartbeat;
  if (plan.secure && plan.multi_host && plan.security_dir.empty())
    return bad_input(
        "a secure multi-host run needs one security folder for all hosts: make it once with "
        "consensus-security init and name it in security.dir or --security-dir "
        "(docs/security.md)");
  return plan;
}

namespace {

/// The config of the clock (`robot_id` 0) or of robot `robot_id`: a fixed participant index
/// and only the peers it must match (dds-clock.xml, dds-robot-<id>.xml). The run's dds.xml
/// (auto index, every index as a peer) stays for tools that join a run.
void add_process_config(PlannedProcess& process, const LaunchOptions& options,
                        const Scenario& scenario, const RunPlan& plan,
                        const ProcessContext& context) {
  dds::NetworkConfig config =
      run::process_config(plan.network, scenario, process.robot_id, context.ports, plan.multi_host);
  const std::string name =
      process.robot_id == 0 ? "clock" : "robot-" + std::to_string(process.robot_id);
  if (options.dds_trace)
    config.trace_file =
        fs::absolute(fs::path(context.run_dir) / ("dds-trace-" + name + ".log")).string();
  process.config_file = (fs::path(context.run_dir) / ("dds-" + name + ".xml")).string();
  process.config_text = dds::cyclone_xml(config);
}

std::string program(const ProcessContext& context, const std::string& name) {
  return (fs::path(context.program_dir) / name).string();
}

}  // namespace

std::vector<PlannedProcess> plan_processes(const LaunchOptions& options, const Scenario& scenario,
                                           const RunPlan& plan, const ProcessContext& context) {
  const std::string window = std::to_string(run::resolve_window(scenario, options.window));
  std::vector<std::string> common = {"--run-id",
                                     std::to_string(plan.run_id),
                                     "--domain",
                                     std::to_string(plan.domain_id),
                                     "--window",
                                     window,
                                     "--discovery-timeout",
                                     std::to_string(plan.timeouts.discovery.count() / 1000.0),
                                     "--stall-timeout",
                                     std::to_string(plan.timeouts.stall.count() / 1000.0),
                                     "--max-steps",
                                     std::to_string(options.max_steps),
                                     "--parent-pid",
                                     std::to_string(context.parent_pid)};
  if (plan.secure) {
    common.push_back("--security");
    common.push_back(plan.security_dir);
  }
  std::vector<PlannedProcess> processes;
  if (plan.runs_clock) {
    PlannedProcess clock;
    clock.kind = PlannedProcess::Kind::Clock;
    clock.name = "clock";
    add_process_config(clock, options, scenario, plan, context);
    clock.argv = {program(context, "consensus-clock"), options.scenario_file, "--report-fd",
                  std::to_string(kReportFd),           "--dds-config",        clock.config_file};
    if (options.realtime) clock.argv.push_back("--realtime");
    if (options.per_robot) clock.argv.push_back("--per-robot");
    clock.argv.insert(clock.argv.end(), common.begin(), common.end());
    clock.report_pipe = true;
    processes.push_back(std::move(clock));
  }
  // Link robots without an address get a consensus-robot each, started first: its port is
  // what the agent needs. Each gets a fresh link key, and so does its agent, over pipes.
  std::vector<int> stand_ins;
  for (int id : plan.robots) {
    const RobotSpec& robot = scenario.robots[std::size_t(scenario.robot_index(id))];
    if (scenario.control.mode != ControlMode::Sampled ||
        robot.hardware.backend != plant::PlantBackend::Link || !robot.hardware.address.empty())
      continue;
    stand_ins.push_back(id);
    PlannedProcess box;
    box.kind = PlannedProcess::Kind::RobotStandIn;
    box.robot_id = id;
    box.name = "consensus-robot " + std::to_string(id);
    box.argv = {program(context, "consensus-robot"),
                options.scenario_file,
                "--id",
                std::to_string(id),
                "--key-fd",
                std::to_string(kLinkKeyFd),
                "--port-fd",
                std::to_string(kRobotPortFd),
                "--counters",
                (fs::path(context.run_dir) / run::robot_link_name(id)).string(),
                "--parent-pid",
                std::to_string(context.parent_pid),
                "--max-steps",
                std::to_string(options.max_steps)};
    if (options.realtime) box.argv.push_back("--free-run");  // the robot's own clock
    box.link_key_pipe = true;
    box.port_pipe = true;
    processes.push_back(std::move(box));
  }
  long next_cpu = 0;
  for (int id : plan.robots) {
    PlannedProcess agent;
    agent.kind = PlannedProcess::Kind::Agent;
    agent.robot_id = id;
    agent.name = "robot " + std::to_string(id);
    add_process_config(agent, options, scenario, plan, context);
    agent.argv = {program(context, "consensus-agent"),
                  options.scenario_file,
                  "--id",
                  std::to_string(id),
                  "--out",
                  context.run_dir,
                  "--dds-config",
                  agent.config_file};
    if (std::find(stand_ins.begin(), stand_ins.end(), id) != stand_ins.end()) {
      agent.argv.push_back("--robot-address");
      agent.robot_address_argument = agent.argv.size();
      agent.argv.push_back("");  // its consensus-robot's port, once reported
      agent.argv.push_back("--link-key-fd");
      agent.argv.push_back(std::to_string(kLinkKeyFd));
      agent.link_key_pipe = true;
    }
    // The agent's own reason of a failure (a link that never came up, say), for the summary.
    agent.argv.push_back("--report-fd");
    agent.argv.push_back(std::to_string(kReportFd));
    agent.report_pipe = true;
    if (options.realtime) agent.argv.push_back("--realtime");
    if (options.realtime && (options.clock_offset_ns != 0 || options.clock_uncertainty_ns != 0))
      agent.argv.insert(agent.argv.end(),
                        {"--clock-offset-ns", std::to_string(options.clock_offset_ns),
                         "--clock-uncertainty-ns", std::to_string(options.clock_uncertainty_ns)});
    if (options.realtime && options.pin_cpus) {
      agent.argv.push_back("--cpu");
      agent.argv.push_back(std::to_string(next_cpu++ % std::max(1L, context.cpu_count)));
    }
    agent.argv.insert(agent.argv.end(), common.begin(), common.end());
    processes.push_back(std::move(agent));
  }
  return processes;
}

}  // namespace consensus::launcher
