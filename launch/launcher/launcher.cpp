// consensus-launch: generates the run's DDS configuration, starts the clock and one process per
// robot, supervises them, and turns their files into a run folder.
#include "launcher.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <random>
#include <thread>

#include "consensus/dds/config.hpp"
#include "consensus/plant/hardware_settings.hpp"
#include "consensus/preflight.hpp"
#include "consensus/run_output.hpp"
#include "consensus/runtime/process.hpp"
#include "consensus/runtime/runtime.hpp"

namespace fs = std::filesystem;

namespace consensus::runtime {

namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

struct Child {
  std::string name;  ///< "clock" or "robot 3"
  pid_t pid = -1;
  bool running = false;
  int status = 0;
};

fs::path program_dir() { return fs::read_symlink("/proc/self/exe").parent_path(); }

/// The sibling programs sit next to this executable.
std::string find_program(const std::string& name) {
  const fs::path here = program_dir();
  const fs::path candidate = here / name;  // build/bin and <prefix>/bin alike
  if (fs::exists(candidate)) return candidate.string();
  throw std::runtime_error("cannot find " + name + " next to " + here.string());
}

// SIGCHLD stays blocked in the launcher, so that it waits for the next child exit with a
// timeout instead of sleeping a fixed period (the run ends when its last process does).
void block_child_exit_signal() {
  sigset_t child_exits;
  sigemptyset(&child_exits);
  sigaddset(&child_exits, SIGCHLD);
  sigprocmask(SIG_BLOCK, &child_exits, nullptr);
}

void wait_for_child_exit(std::chrono::milliseconds timeout) {
  sigset_t child_exits;
  sigemptyset(&child_exits);
  sigaddset(&child_exits, SIGCHLD);
  const timespec limit{0, long(std::chrono::nanoseconds(timeout).count())};
  sigtimedwait(&child_exits, nullptr, &limit);  // EINTR (Ctrl-C) and EAGAIN are fine
}

// posix_spawn, not fork: fork would copy the launcher's page tables and make every page it
// touches afterwards fault copy-on-write (with TLB shootdowns, expensive on a virtual machine),
// once per robot.
pid_t spawn(const std::vector<std::string>& argv) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawnattr_t attributes;
  posix_spawnattr_init(&attributes);
  // Own process group: Ctrl-C reaches the launcher only, which forwards a clean SIGTERM.
  // Default SIGINT/SIGTERM handling and no blocked signals (SIGCHLD is blocked here).
  sigset_t defaults, none;
  sigemptyset(&defaults);
  sigaddset(&defaults, SIGINT);
  sigaddset(&defaults, SIGTERM);
  sigemptyset(&none);
  posix_spawnattr_setflags(&attributes,
                           POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETSIGMASK);
  posix_spawnattr_setpgroup(&attributes, 0);
  posix_spawnattr_setsigdefault(&attributes, &defaults);
  posix_spawnattr_setsigmask(&attributes, &none);
  pid_t pid = 0;
  const int error = posix_spawn(&pid, args[0], nullptr, &attributes, args.data(), environ);
  posix_spawnattr_destroy(&attributes);
  if (error != 0) throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(error));
  return pid;
}

std::string describe_exit(const Child& child) {
  if (WIFSIGNALED(child.status))
    return child.name + " (pid " + std::to_string(child.pid) + ") was killed by signal " +
           std::to_string(WTERMSIG(child.status));
  return child.name + " (pid " + std::to_string(child.pid) + ") exited with status " +
         std::to_string(WEXITSTATUS(child.status));
}

/// Longest wait for a consensus-robot to report its port.
constexpr auto kRobotBoxStartTimeout = 10s;

/// The port a consensus-robot wrote (atomically, by rename) into `file`. Throws if the robot
/// exits first or does not report within `timeout`.
std::string await_port_file(const fs::path& file, Child& robot, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    std::ifstream in(file);
    std::string port;
    if (in >> port) {
      fs::remove(file);
      return port;
    }
    int status = 0;
    if (waitpid(robot.pid, &status, WNOHANG) == robot.pid) {
      robot.running = false;
      robot.status = status;
      throw std::runtime_error(describe_exit(robot) + " before it reported its port");
    }
    std::this_thread::sleep_for(5ms);
  }
  throw std::runtime_error(
      robot.name + " reported no port within " +
      seconds_text(std::chrono::duration_cast<std::chrono::milliseconds>(timeout)));
}

bool failed(const Child& child) {
  return !(WIFEXITED(child.status) && WEXITSTATUS(child.status) == 0);
}

const HostSpec* find_host(const Scenario& scenario, const std::string& name) {
  for (const HostSpec& host : scenario.hosts)
    if (host.name == name) return &host;
  return nullptr;
}

}  // namespace

int run_launch(const LaunchOptions& options) {
  install_stop_signals();
  const std::optional<Scenario> loaded =
      load_scenario_or_log(options.scenario_file, "consensus-launch");
  if (!loaded) return kBadInput;
  const Scenario& scenario = *loaded;
  if (!preflight_gate(scenario, options.ignore_check, "consensus-launch")) return kPreflightRefused;

  // Which processes run here.
  const bool multi_host = !options.host.empty();
  const HostSpec* host = nullptr;
  if (multi_host) {
    host = find_host(scenario, options.host);
    if (!host) {
      log_line("consensus-launch: host '" + options.host + "' is not in the scenario's hosts");
      return kBadInput;
    }
  }
  std::vector<int> robots;
  for (const RobotSpec& robot : scenario.robots)
    if (!multi_host || robot.host == options.host) robots.push_back(robot.id);
  const bool runs_clock = !multi_host || scenario.clock_host == options.host;
  if (robots.empty() && !runs_clock) {
    log_line("consensus-launch: nothing of scenario '" + scenario.name + "' runs on host '" +
             options.host + "'");
    return kBadInput;
  }

  // Run identity: random for a local run (concurrent runs never meet), shared by every host
  // of a multi-host run (derived from the scenario unless given).
  std::uint64_t run_id = options.run_id;
  if (run_id == 0) {
    if (multi_host) {
      run_id = resolve_run_id(Connection{}, scenario);
    } else {
      std::random_device random;
      run_id = (std::uint64_t(random()) << 32 | random()) | 1;
    }
  }
  const std::uint32_t domain_id = std::uint32_t(1 + run_id % 220);  // Cyclone admits 0..232

  dds::NetworkConfig network;
  network.tag = run_tag(run_id);
  if (multi_host) {
    network.network_interface = host->address;
    network.peers.clear();
    for (const HostSpec& h : scenario.hosts) network.peers.push_back(h.address);
  }
  if (!multi_host) {
    network.max_message_size = 65000;  // loopback's MTU is 64 KiB: one datagram per batch
    network.fragment_size = 16000;
  }
  // Participant indices are per domain and host. Runs whose random domain ids collide then
  // share the range, so leave room for a few of them besides tools such as ddsperf.
  const int processes = int(robots.size()) + 1;
  network.max_participant_index =
      std::min(119, std::max(dds::participant_index_for(processes), 3 * processes + 8));

  try {
    const std::string out =
        strip_trailing_slashes(options.out_dir.empty() ? "runs/" + scenario.name : options.out_dir);
    std::optional<RunFolder> folder;
    std::string dir;
    if (multi_host) {
      // Hosts of one run share the folder name; each writes its own robots' files into it.
      fs::create_directories(out);
      for (int id : robots)
        if (fs::exists(fs::path(out) / robot_csv_name(id)) && !options.overwrite)
          throw std::runtime_error(out + " already holds " + robot_csv_name(id) +
                                   " (use --overwrite to replace it)");
      dir = out;
    } else {
      const auto parent = fs::path(out).parent_path();
      if (!parent.empty()) fs::create_directories(parent);
      folder.emplace(out, options.overwrite);
      dir = folder->staging();
    }
    const std::string config_file =
        (fs::path(dir) / (multi_host ? "dds-" + options.host + ".xml" : "dds.xml")).string();
    {
      std::ofstream xml(config_file);
      xml << dds::cyclone_xml(network);
      if (!xml) throw std::runtime_error("cannot write " + config_file);
    }
    if (runs_clock)
      write_run_metadata(dir, scenario, options.command_line,
                         TransportInfo{network.tag, domain_id});

    const std::string window = std::to_string(resolve_window(scenario, options.window));
    const std::vector<std::string> common = {
        "--run-id",
        std::to_string(run_id),
        "--domain",
        std::to_string(domain_id),
        "--dds-config",
        config_file,
        "--window",
        window,
        "--discovery-timeout",
        std::to_string(options.timeouts.discovery.count() / 1000.0),
        "--stall-timeout",
        std::to_string(options.timeouts.stall.count() / 1000.0)};
    std::vector<Child> children;
    block_child_exit_signal();
    auto launch = [&](const std::string& name, std::vector<std::string> argv) {
      argv.insert(argv.end(), common.begin(), common.end());
      children.push_back(Child{name, spawn(argv), true, 0});
    };
    if (runs_clock) launch("clock", {find_program("consensus-clock"), options.scenario_file});
    // Link robots without an address get a consensus-robot each, started first: its port is
    // what the agent needs.
    std::map<int, std::string> robot_address;
    for (int id : robots) {
      const RobotSpec& robot = scenario.robots[std::size_t(scenario.robot_index(id))];
      if (scenario.control.mode != ControlMode::Sampled ||
          robot.hardware.backend != plant::PlantBackend::Link || !robot.hardware.address.empty())
        continue;
      const fs::path port_file = fs::path(dir) / ("robot_" + std::to_string(id) + ".port");
      const std::string name = "consensus-robot " + std::to_string(id);
      children.push_back(
          Child{name,
                spawn({find_program("consensus-robot"), options.scenario_file, "--id",
                       std::to_string(id), "--port-file", port_file.string(), "--counters",
                       (fs::path(dir) / robot_link_name(id)).string()}),
                true, 0});
      try {
        robot_address[id] =
            "127.0.0.1:" + await_port_file(port_file, children.back(), kRobotBoxStartTimeout);
      } catch (...) {
        for (const Child& child : children)
          if (child.running) kill(child.pid, SIGTERM);  // nothing may outlive a failed start
        throw;
      }
    }
    for (int id : robots) {
      std::vector<std::string> argv = {find_program("consensus-agent"),
                                       options.scenario_file,
                                       "--id",
                                       std::to_string(id),
                                       "--out",
                                       dir};
      if (robot_address.count(id)) {
        argv.push_back("--robot-address");
        argv.push_back(robot_address[id]);
      }
      launch("robot " + std::to_string(id), argv);
    }
    std::cout << "launch: run " << run_tag(run_id) << ": " << (runs_clock ? "clock + " : "")
              << robots.size() << " robot process(es)" << (multi_host ? " on " + options.host : "")
              << ", window " << window << " steps, run folder " << out << std::endl;

    // Supervise: the first failure stops everything.
    const auto limit = options.timeout.count() > 0
                           ? std::chrono::duration_cast<Clock::duration>(options.timeout)
                           : std::chrono::duration_cast<Clock::duration>(
                                 std::chrono::duration<double>(120.0 + 10.0 * scenario.horizon()));
    const auto started = Clock::now();
    trace("spawned", started);
    std::string failure;
    std::optional<Clock::time_point> terminate_at, kill_at;
    auto running = [&] {
      return std::any_of(children.begin(), children.end(),
                         [](const Child& c) { return c.running; });
    };
    while (running()) {
      int status = 0;
      const pid_t pid = waitpid(-1, &status, WNOHANG);
      if (pid > 0) {
        for (Child& child : children)
          if (child.pid == pid) {
            child.running = false;
            child.status = status;
            trace(child.name + " exited");
            if (failed(child) && failure.empty()) failure = describe_exit(child);
          }
        continue;
      }
      const auto now = Clock::now();
      if (failure.empty() && stop_requested.load()) failure = "interrupted";
      if (failure.empty() && now - started > limit)
        failure = "the run exceeded its wall-time limit of " +
                  std::to_string(std::chrono::duration<double>(limit).count()) + " s";
      if (!failure.empty() && !terminate_at) {
        // Let the clock tell the survivors first (they then close their files), then insist.
        terminate_at = now + (failure == "interrupted" ? 0s : 3s);
        kill_at = *terminate_at + 5s;
      }
      if (terminate_at && now >= *terminate_at) {
        for (const Child& child : children)
          if (child.running) kill(child.pid, SIGTERM);
        terminate_at = Clock::time_point::max();
      }
      if (kill_at && now >= *kill_at)
        for (const Child& child : children)
          if (child.running) kill(child.pid, SIGKILL);
      wait_for_child_exit(10ms);
    }

    if (!failure.empty()) {
      log_line(std::string("consensus-launch: run failed: ") + failure);
      if (runs_clock) write_failed_run_summary(dir, scenario, failure);
      if (folder) folder->commit();  // keep what the survivors wrote, for inspection
      log_line(std::string("consensus-launch: partial run folder: ") + out);
      return failure == "interrupted" ? kInterrupted : kFailure;
    }
    if (runs_clock) {
      bool all_here = true;
      for (const RobotSpec& robot : scenario.robots)
        all_here = all_here && fs::exists(fs::path(dir) / robot_metrics_name(robot.id));
      if (all_here) {
        const RunSummary summary = summarize_run(dir, scenario, "");
        if (folder) folder->commit();
        std::cout << summary.one_line(scenario) << "\n"
                  << "run folder: " << out << "\n";
      } else {
        if (folder) folder->commit();
        std::cout << "launch: this host's part is done; the other hosts' files are not in " << out
                  << ", so no summary was made here\n";
      }
    } else {
      std::cout << "launch: robots " << robots.size() << " done on " << options.host << "\n";
    }
    return kSuccess;
  } catch (const std::exception& e) {
    log_line(std::string("consensus-launch: ") + e.what());
    return kFailure;
  }
}

}  // namespace consensus::runtime
