// consensus-launch: generates the run's DDS configuration, starts the clock and one process per
// robot, supervises them, and turns their files into a run folder.
#include "launcher.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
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
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/live/foxglove_server.hpp"
#include "consensus/plant/hardware_settings.hpp"
#include "consensus/plant/link_key.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/run/window.hpp"
#include "consensus/scenario/preflight.hpp"
#include "remote_hosts.hpp"
#include "run_recording.hpp"
#include "security_material.hpp"

using consensus::method::ControlMode;
using consensus::scenario::HostSpec;
using consensus::scenario::kPreflightRefused;
using consensus::scenario::preflight_gate;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;

namespace fs = std::filesystem;

namespace consensus::launcher {

using run::check_robot_files;
using run::check_run_folder_name;
using run::check_run_target;
using run::install_stop_signals;
using run::load_scenario_or_log;
using run::log_line;
using run::PortReservation;
using run::process_config;
using run::ProcessPorts;
using run::require_room_for_run;
using run::resolve_window;
using run::robot_csv_name;
using run::robot_link_name;
using run::robot_metrics_name;
using run::run_tag;
using run::RunFolder;
using run::RunSummary;
using run::RunTargetRefused;
using run::scaled_default_timeout;
using run::scaled_lease_duration;
using run::seconds_text;
using run::stop_requested;
using run::strip_trailing_slashes;
using run::summarize_run;
using run::Timeouts;
using run::tool_config;
using run::trace;
using run::TransportInfo;
using run::write_failed_run_summary;
using run::write_run_metadata;
using run::write_text_file;

namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

/// Run ids map onto DDS domains 1..kDomainSpread: inside Cyclone's 0..230 (dds::kMaxDomainId),
/// clear of the default domain 0 that other DDS programs use.
constexpr std::uint64_t kDomainSpread = 220;
/// Automatic wall-time limit of a run: start-up and discovery, plus a generous rate for the
/// simulated horizon (distributed runs take well under 1 s per simulated second).
constexpr double kRunTimeoutBase = 120.0;          // [s]
constexpr double kRunTimeoutPerSimulatedS = 10.0;  // [s per simulated s]
/// No limit exceeds a year (automatic or --timeout): steady_clock counts int64 nanoseconds
/// (292 years), and no run lasts that long.
constexpr double kRunTimeoutMax = 365.0 * 24 * 3600;  // [s]
/// After a failure the clock tells the survivors first (they then close their files), so
/// SIGTERM waits this long; an interrupt is forwarded at once.
constexpr auto kTerminateDelay = 3s;
/// SIGKILL follows SIGTERM after this long: enough to write metrics and leave DDS cleanly.
constexpr auto kKillDelay = 5s;
/// How long the supervisor sleeps for a child's exit before it checks the clock again.
constexpr auto kSupervisePoll = 10ms;

/// MaxAutoParticipantIndex for `processes` processes of one run on one host. Indices are per
/// domain and host, and runs whose random domain ids collide share the range: leave room for
/// about three such runs (3 per process, 8 spare) besides tools such as ddsperf.
int participant_index_limit(int processes) {
  return std::min(dds::kMaxParticipantIndexLimit,
                  std::max(dds::participant_index_for(processes), 3 * processes + 8));
}

struct Child {
  std::string name;  ///< "clock" or "robot 3"
  pid_t pid = -1;
  bool running = false;
  int status = 0;
  int report = -1;          ///< an agent's --report-fd pipe (read end), -1 if none
  std::string report_text;  ///< what it wrote there: its own reason of a failure
};

/// The file descriptor consensus-clock writes the reason of a failed run to (--report-fd), and
/// an agent its own (the same number in another process).
constexpr int kClockReportFd = 3;
/// The descriptors a link key arrives on (consensus-robot --key-fd, consensus-agent
/// --link-key-fd) and consensus-robot reports its bound port on (--port-fd): pipes from and to
/// the launcher alone, nothing on a command line or in a folder anyone else could read or
/// plant (docs/hardware.md, "Threat model and keys").
constexpr int kLinkKeyFd = 4;
constexpr int kRobotPortFd = 5;

/// A pipe whose two ends are close-on-exec and above the descriptors children get (so a
/// dup2 onto kClockReportFd..kRobotPortFd never meets one of them).
struct Pipe {
  int read = -1, write = -1;
};
Pipe make_pipe() {
  int ends[2];
  if (pipe2(ends, O_CLOEXEC) != 0)
    throw std::runtime_error(std::string("cannot create a pipe: ") + std::strerror(errno));
  Pipe pipe;
  pipe.read = fcntl(ends[0], F_DUPFD_CLOEXEC, 10);
  pipe.write = fcntl(ends[1], F_DUPFD_CLOEXEC, 10);
  ::close(ends[0]);
  ::close(ends[1]);
  if (pipe.read < 0 || pipe.write < 0)
    throw std::runtime_error(std::string("cannot move a pipe: ") + std::strerror(errno));
  return pipe;
}
void close_fd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

/// A key handed to a child: written into a fresh pipe whose write end is then closed, so the
/// child reads it and end of file. Returns the read end to give the child.
int key_pipe(const plant::LinkKey& key) {
  Pipe pipe = make_pipe();
  std::string text = plant::link_key_text(key);
  const bool written = ::write(pipe.write, text.data(), text.size()) == ssize_t(text.size());
  std::fill(text.begin(), text.end(), '\0');
  close_fd(pipe.write);
  if (!written) {
    close_fd(pipe.read);
    throw std::runtime_error(std::string("cannot write a link key to its pipe: ") +
                             std::strerror(errno));
  }
  return pipe.read;
}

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

/// "Permission denied (EACCES)": the text and the symbolic name of an errno value.
std::string errno_text(int error) {
  const char* name = strerrorname_np(error);
  return std::string(std::strerror(error)) + (name ? std::string(" (") + name + ")" : "");
}

// posix_spawn, not fork: fork would copy the launcher's page tables and make every page it
// touches afterwards fault copy-on-write (with TLB shootdowns, expensive on a virtual machine),
// once per robot.
// A failure (EAGAIN at the process limit, EACCES for a program without execute permission)
// throws "cannot start robot 3: ...", naming the process by `name`.
// `inherit` maps the launcher's descriptors onto the child's (source, target).
pid_t spawn(const std::string& name, const std::vector<std::string>& argv,
            const std::vector<std::pair<int, int>>& inherit = {}) {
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
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  for (const auto& [source, target] : inherit)
    posix_spawn_file_actions_adddup2(&files, source, target);
  pid_t pid = 0;
  const int error = posix_spawn(&pid, args[0], &files, &attributes, args.data(), environ);
  posix_spawn_file_actions_destroy(&files);
  posix_spawnattr_destroy(&attributes);
  if (error != 0)
    throw std::runtime_error("cannot start " + name + ": " + errno_text(error) + ", program " +
                             argv[0]);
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

/// The port a consensus-robot wrote to its --port-fd pipe (`fd`, the read end; closed here).
/// Throws if the robot exits first, closes the pipe without a port, or does not report within
/// `timeout`.
std::string await_port(int fd, Child& robot, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  std::string text;
  bool closed = false;
  while (Clock::now() < deadline && !closed && text.find('\n') == std::string::npos) {
    pollfd ready{fd, POLLIN, 0};
    if (::poll(&ready, 1, 20) > 0) {
      char buffer[32];
      const ssize_t n = ::read(fd, buffer, sizeof buffer);
      if (n > 0) text.append(buffer, std::size_t(n));
      if (n == 0) closed = true;
      if (n < 0 && errno != EINTR && errno != EAGAIN) closed = true;
    }
    if (text.size() > 16) break;  // no port is that long
  }
  ::close(fd);
  const std::string port = text.substr(0, text.find('\n'));
  const bool valid = !port.empty() && port.size() <= 5 &&
                     port.find_first_not_of("0123456789") == std::string::npos &&
                     std::stoi(port) > 0 && std::stoi(port) <= 65535;
  if (valid && text.find('\n') != std::string::npos) return port;
  int status = 0;
  if (waitpid(robot.pid, &status, closed ? 0 : WNOHANG) == robot.pid) {
    robot.running = false;
    robot.status = status;
    throw std::runtime_error(describe_exit(robot) + " before it reported its port");
  }
  if (!text.empty())
    throw std::runtime_error(robot.name + " reported no valid port: '" + port + "'");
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

/// One launch in its phases: plan (which processes, run identity, DDS config), spawn (run
/// folder, config file, children), supervise (until every child exited; the first failure
/// stops everything), finish (summary or partial folder, exit code).
class Launch {
 public:
  Launch(const LaunchOptions& options, const Scenario& scenario)
      : options_(options), scenario_(scenario), multi_host_(!options.host.empty()) {}

  /// Returns an exit code if the scenario has nothing to run here.
  std::optional<int> plan() {
    const HostSpec* host = nullptr;
    if (multi_host_ && options_.realtime && !options_.clock_offsets_bounded) {
      // The start instant and the send stamps are on the clock host's CLOCK_MONOTONIC, which
      // each host's processes reach by its measured offset: only the one-command run over ssh
      // measures and bounds the offsets (clock_offsets.hpp, docs/hardware.md "Several hosts").
      log_line(
          "consensus-launch: real time over hosts started by hand is refused: several hosts "
          "need their clock offsets measured, which the one-command run over ssh does "
          "(docs/hardware.md, \"Several hosts\")");
      return exit_code::kBadInput;
    }
    if (multi_host_) {
      host = find_host(scenario_, options_.host);
      if (!host) {
        log_line("consensus-launch: host '" + options_.host + "' is not in the scenario's hosts");
        return exit_code::kBadInput;
      }
    }
    for (const RobotSpec& robot : scenario_.robots)
      if (!multi_host_ || robot.host == options_.host) robots_.push_back(robot.id);
    runs_clock_ = !multi_host_ || scenario_.clock_host == options_.host;
    if (robots_.empty() && !runs_clock_) {
      log_line("consensus-launch: nothing of scenario '" + scenario_.name + "' runs on host '" +
               options_.host + "'");
      return exit_code::kBadInput;
    }

    // Run identity: random for a local run (concurrent runs never meet). The hosts of a
    // multi-host run must share theirs without talking first, and a per-scenario default would
    // let two launches of one scenario meet: so the user gives one id to every host.
    run_id_ = options_.run_id;
    if (run_id_ == 0 && multi_host_) {
      log_line(
          "consensus-launch: a multi-host run needs --run-id ID, the same on every host "
          "and new for every launch (for example --run-id $(date +%s)), so that two "
          "launches of '" +
          scenario_.name + "' never meet");
      return exit_code::kBadInput;
    }
    if (run_id_ == 0) {
      std::random_device random;
      run_id_ = (std::uint64_t(random()) << 32 | random()) | 1;
    }
    domain_id_ = std::uint32_t(1 + run_id_ % kDomainSpread);
    // Every process listens on fixed ports: a local run reserves a block of its own (held
    // until the launcher ends), a multi-host run uses fixed indices in its domain.
    if (!multi_host_) {
      try {
        reservation_.emplace(2 * (int(scenario_.robots.size()) + 1), run_id_);
      } catch (const std::runtime_error& e) {
        log_line(std::string("consensus-launch: ") + e.what());
        return exit_code::kFailure;
      }
    }
    ports_ =
        ProcessPorts(scenario_, domain_id_,
                     reservation_ ? std::optional<int>(reservation_->first_port()) : std::nullopt);
    timeouts_ = options_.timeouts;
    const int robot_count = int(scenario_.robots.size());
    if (!options_.discovery_timeout_given)
      timeouts_.discovery = scaled_default_timeout(robot_count);
    if (!options_.stall_timeout_given) timeouts_.stall = scaled_default_timeout(robot_count);

    network_.tag = run_tag(run_id_);
    if (multi_host_) {
      network_.network_interface = host->address;
      network_.peers.clear();
      for (const HostSpec& h : scenario_.hosts) network_.peers.push_back(h.address);
    } else {
      network_.max_message_size = dds::kLoopbackMaxMessageSize;
      network_.fragment_size = dds::kLoopbackFragmentSize;
    }
    // dds.xml is for tools that join the run. Multi-host: auto index, peers every index of
    // the hosts; local: ephemeral ports and the run's processes as peers (tool_config).
    network_.max_participant_index = participant_index_limit(int(robots_.size()) + 1);
    network_.lease_duration = scaled_lease_duration(int(scenario_.robots.size()));

    secure_ = options_.secure || !options_.security_dir.empty() || scenario_.security.enabled;
    security_dir_ = !options_.security_dir.empty() ? options_.security_dir : scenario_.security.dir;
    // Secure runs keep 100 ms: the key exchange after each handshake goes over reliable
    // volatile writers whose first message can precede the peer's match, and each such repair
    // waits a heartbeat (500 ms made secure start-up 2.8 s instead of 0.9 s).
    if (!multi_host_ && !options_.realtime && !secure_)
      network_.heartbeat_interval = dds::kLocalLockstepHeartbeat;
    if (secure_ && multi_host_ && security_dir_.empty()) {
      log_line(
          "consensus-launch: a secure multi-host run needs one security folder for all hosts: "
          "make it once with consensus-security init and name it in security.dir or "
          "--security-dir (docs/security.md)");
      return exit_code::kBadInput;
    }
    return std::nullopt;
  }

  /// A secure run's material: the given folder, checked, or a new CA for this run, outside
  /// the run folder. Fails closed: anything missing throws, and the run does not start.
  void prepare_security() {
    if (!secure_) return;
    const auto t0 = Clock::now();
    if (security_dir_.empty()) {
      std::vector<std::string> orphans;
      run_security_.emplace(scenario_, orphans);
      for (const std::string& orphan : orphans)
        log_line("consensus-launch: removed the security material of a killed launch: " + orphan);
      security_dir_ = run_security_->path();
    } else {
      security_dir_ = fs::absolute(security_dir_).string();
      std::vector<std::string> participants;
      if (runs_clock_) participants.push_back(dds::clock_participant());
      for (int id : robots_) participants.push_back(dds::robot_participant(id));
      const std::string problem =
          security::check_security_folder(scenario_, security_dir_, participants);
      if (!problem.empty()) throw std::runtime_error("secure run refused: " + problem);
    }
    trace("security material ready", t0);
  }

  void spawn() {
    out_ = strip_trailing_slashes(options_.out_dir.empty() ? "runs/" + scenario_.name
                                                           : options_.out_dir);
    require_room_for_run(scenario_, out_);  // before anything is written or started
    prepare_security();
    if (multi_host_) {
      // Hosts of one run share the folder name; each writes its own robots' files into it.
      fs::create_directories(out_);
      for (int id : robots_)
        if (fs::exists(fs::path(out_) / robot_csv_name(id)) && !options_.overwrite)
          throw std::runtime_error(out_ + " already holds " + robot_csv_name(id) +
                                   " (use --overwrite to replace it)");
      dir_ = out_;
    } else {
      folder_.emplace(out_, options_.overwrite);  // checked by run_launch, and again here
      for (const std::string& stale : folder_->stale_partials())
        log_line("consensus-launch: found " + stale);
      dir_ = folder_->staging();
    }
    const std::string config_file =
        (fs::path(dir_) / (multi_host_ ? "dds-" + options_.host + ".xml" : "dds.xml")).string();
    write_text_file(
        config_file,
        dds::cyclone_xml(multi_host_ ? network_ : tool_config(network_, scenario_, ports_)));
    if (runs_clock_)
      write_run_metadata(dir_, scenario_, options_.command_line,
                         TransportInfo{network_.tag, domain_id_});

    if (runs_clock_) start_recording();
    const std::string window = std::to_string(resolve_window(scenario_, options_.window));
    const std::vector<std::string> common = {"--run-id",
                                             std::to_string(run_id_),
                                             "--domain",
                                             std::to_string(domain_id_),
                                             "--window",
                                             window,
                                             "--discovery-timeout",
                                             std::to_string(timeouts_.discovery.count() / 1000.0),
                                             "--stall-timeout",
                                             std::to_string(timeouts_.stall.count() / 1000.0),
                                             "--max-steps",
                                             std::to_string(options_.max_steps),
                                             "--parent-pid",
                                             std::to_string(::getpid())};
    std::vector<std::string> with_security = common;
    if (secure_) {
      with_security.push_back("--security");
      with_security.push_back(security_dir_);
    }
    block_child_exit_signal();
    try {
      start_children(with_security, window);
      if (recording_)
        recording_->start(std::to_string(children_.size()) + " processes, run " + run_tag(run_id_));
    } catch (const std::exception& e) {
      // Nothing may outlive a failed start, and nothing of the run folder may go while a
      // started process still reads its dds.xml: stop them all and wait for them first.
      const std::size_t started = std::size_t(std::count_if(
          children_.begin(), children_.end(), [](const Child& c) { return c.running; }));
      stop_children();
      throw std::runtime_error(std::string(e.what()) + "; stopped the " + std::to_string(started) +
                               " process(es) already started" +
                               (folder_ ? ", no run folder kept" : ""));
    }
  }

  /// Stops every child still running and waits for all of them: SIGTERM (and SIGCONT, for a
  /// stopped process) at once, SIGKILL after kKillDelay.
  void stop_children() {
    auto reap = [&] {
      bool any = false;
      for (Child& child : children_) {
        if (!child.running) continue;
        int status = 0;
        if (waitpid(child.pid, &status, WNOHANG) == child.pid) {
          child.running = false;
          child.status = status;
        } else {
          any = true;
        }
      }
      return any;
    };
    for (const Child& child : children_)
      if (child.running) {
        kill(child.pid, SIGTERM);
        kill(child.pid, SIGCONT);
      }
    const auto kill_at = Clock::now() + kKillDelay;
    bool killed = false;
    while (reap()) {
      if (!killed && Clock::now() >= kill_at) {
        for (const Child& child : children_)
          if (child.running) kill(child.pid, SIGKILL);
        killed = true;
      }
      wait_for_child_exit(kSupervisePoll);
    }
  }

  /// The clock, the consensus-robot stand-ins and the agents, with `common` options.
  void start_children(const std::vector<std::string>& common, const std::string& window) {
    auto launch = [&](const std::string& name, std::vector<std::string> argv,
                      const std::vector<std::pair<int, int>>& inherit = {}) {
      argv.insert(argv.end(), common.begin(), common.end());
      children_.push_back(Child{name, launcher::spawn(name, argv, inherit), true, 0, -1, {}});
    };
    if (runs_clock_) {
      int ends[2];
      if (pipe2(ends, O_CLOEXEC | O_NONBLOCK) != 0)
        throw std::runtime_error(std::string("cannot create a pipe: ") + std::strerror(errno));
      if (ends[1] == kClockReportFd) {  // dup2 onto itself would keep close-on-exec
        const int moved = fcntl(ends[1], F_DUPFD_CLOEXEC, kClockReportFd + 1);
        ::close(ends[1]);
        ends[1] = moved;
      }
      clock_report_ = ends[0];
      std::vector<std::string> clock = {
          find_program("consensus-clock"), options_.scenario_file, "--report-fd",
          std::to_string(kClockReportFd),  "--dds-config",         write_process_config(0)};
      if (options_.realtime) clock.push_back("--realtime");
      if (options_.per_robot) clock.push_back("--per-robot");
      launch("clock", clock, {{ends[1], kClockReportFd}});
      ::close(ends[1]);
    }
    // Link robots without an address get a consensus-robot each, started first: its port is
    // what the agent needs. Each gets a fresh link key, and so does its agent, over pipes.
    std::map<int, std::string> robot_address;
    std::map<int, plant::LinkKey> robot_key;
    for (int id : robots_) {
      const RobotSpec& robot = scenario_.robots[std::size_t(scenario_.robot_index(id))];
      if (scenario_.control.mode != ControlMode::Sampled ||
          robot.hardware.backend != plant::PlantBackend::Link || !robot.hardware.address.empty())
        continue;
      const std::string name = "consensus-robot " + std::to_string(id);
      std::vector<std::string> argv = {find_program("consensus-robot"),
                                       options_.scenario_file,
                                       "--id",
                                       std::to_string(id),
                                       "--key-fd",
                                       std::to_string(kLinkKeyFd),
                                       "--port-fd",
                                       std::to_string(kRobotPortFd),
                                       "--counters",
                                       (fs::path(dir_) / robot_link_name(id)).string(),
                                       "--parent-pid",
                                       std::to_string(::getpid()),
                                       "--max-steps",
                                       std::to_string(options_.max_steps)};
      if (options_.realtime) argv.push_back("--free-run");  // the robot's own clock
      robot_key[id] = plant::generate_link_key();
      int key_fd = key_pipe(robot_key[id]);
      Pipe port = make_pipe();
      pid_t pid = -1;
      try {
        pid = launcher::spawn(name, argv, {{key_fd, kLinkKeyFd}, {port.write, kRobotPortFd}});
      } catch (...) {
        close_fd(key_fd);
        close_fd(port.read);
        close_fd(port.write);
        throw;
      }
      close_fd(key_fd);
      close_fd(port.write);  // the robot holds the only write end: end of file when it exits
      children_.push_back(Child{name, pid, true, 0, -1, {}});
      robot_address[id] =
          "127.0.0.1:" + await_port(port.read, children_.back(), kRobotBoxStartTimeout);
    }
    long next_cpu = 0;
    for (int id : robots_) {
      std::vector<std::string> argv = {find_program("consensus-agent"),
                                       options_.scenario_file,
                                       "--id",
                                       std::to_string(id),
                                       "--out",
                                       dir_,
                                       "--dds-config",
                                       write_process_config(id)};
      std::vector<std::pair<int, int>> inherit;
      int key_fd = -1;
      if (robot_address.count(id)) {
        argv.push_back("--robot-address");
        argv.push_back(robot_address[id]);
        argv.push_back("--link-key-fd");
        argv.push_back(std::to_string(kLinkKeyFd));
        key_fd = key_pipe(robot_key[id]);
        inherit.emplace_back(key_fd, kLinkKeyFd);
      }
      // The agent's own reason of a failure (a link that never came up, say), for the summary.
      Pipe report = make_pipe();
      fcntl(report.read, F_SETFL, O_NONBLOCK);
      inherit.emplace_back(report.write, kClockReportFd);
      argv.push_back("--report-fd");
      argv.push_back(std::to_string(kClockReportFd));
      if (options_.realtime) argv.push_back("--realtime");
      if (options_.realtime &&
          (options_.clock_offset_ns != 0 || options_.clock_uncertainty_ns != 0))
        argv.insert(argv.end(),
                    {"--clock-offset-ns", std::to_string(options_.clock_offset_ns),
                     "--clock-uncertainty-ns", std::to_string(options_.clock_uncertainty_ns)});
      if (options_.realtime && options_.pin_cpus) {
        argv.push_back("--cpu");
        argv.push_back(std::to_string(next_cpu++ % std::max(1L, sysconf(_SC_NPROCESSORS_ONLN))));
      }
      try {
        launch("robot " + std::to_string(id), argv, inherit);
      } catch (...) {
        close_fd(key_fd);
        close_fd(report.read);
        close_fd(report.write);
        throw;
      }
      close_fd(key_fd);
      close_fd(report.write);
      children_.back().report = report.read;
    }
    for (auto& [id, key] : robot_key) key.fill(0);
    std::cout << "launch: run " << run_tag(run_id_) << ": " << (runs_clock_ ? "clock + " : "")
              << robots_.size() << " robot process(es)"
              << (multi_host_ ? " on " + options_.host : "") << (secure_ ? ", secure" : "")
              << (options_.realtime ? ", real time" : ", window " + window + " steps")
              << ", run folder " << out_ << std::endl;
  }

  /// Waits until every child exited; returns why the run failed ("" if it did not).
  ///
  /// An agent that exits with exit_code::kStoppedByOther is a consequence: the clock stopped it
  /// because something else failed (so is a consensus-robot's 3, its watchdog's: its agent went
  /// silent), and so is any exit after the launcher's own SIGTERM. The reason is, in this
  /// order: an interrupt, the first other child that failed (with the clock's account of it,
  /// if any), the wall-time limit, the clock's reason (it names a robot that went silent, e.g.
  /// a frozen one, which never exits by itself), and only then a robot stopped by the clock.
  std::string supervise() {
    const double automatic_s =
        std::min(kRunTimeoutMax, kRunTimeoutBase + kRunTimeoutPerSimulatedS * scenario_.horizon());
    const double limit_s = options_.timeout.count() > 0
                               ? std::min(double(options_.timeout.count()), kRunTimeoutMax)
                               : automatic_s;
    const auto limit =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(limit_s));
    const auto started = Clock::now();
    trace("spawned", started);
    std::string failure, consequence;
    const Child* cause = nullptr;  ///< the first child that failed by itself
    std::optional<Clock::time_point> terminate_at, kill_at;
    bool terminating = false;  ///< SIGTERM sent to what was left
    auto running = [&] {
      return std::any_of(children_.begin(), children_.end(),
                         [](const Child& c) { return c.running; });
    };
    while (running()) {
      read_clock_report();
      read_agent_reports();
      record();
      int status = 0;
      const pid_t pid = waitpid(-1, &status, WNOHANG);
      if (pid > 0) {
        for (Child& child : children_)
          if (child.pid == pid) {
            child.running = false;
            child.status = status;
            trace(child.name + " exited");
            if (!failed(child)) continue;
            // After the launcher's own SIGTERM an exit says nothing about the cause either.
            if ((WIFEXITED(status) && WEXITSTATUS(status) == exit_code::kStoppedByOther) ||
                terminating) {
              if (consequence.empty()) consequence = describe_exit(child);
            } else if (failure.empty()) {
              failure = describe_exit(child);
              cause = &child;
            }
          }
        continue;
      }
      const auto now = Clock::now();
      if (failure.empty() && stop_requested.load()) failure = "interrupted";
      if (failure.empty() && now - started > limit)
        failure = "the run exceeded its wall-time limit of " +
                  seconds_text(std::chrono::duration_cast<std::chrono::milliseconds>(limit));
      if ((!failure.empty() || !consequence.empty()) && !terminate_at) {
        terminate_at = now + (failure == "interrupted" ? Clock::duration(0) : kTerminateDelay);
        kill_at = *terminate_at + kKillDelay;
      }
      if (terminate_at && now >= *terminate_at) {
        for (const Child& child : children_)
          if (child.running) {
            kill(child.pid, SIGTERM);
            kill(child.pid, SIGCONT);  // a stopped (frozen) process handles SIGTERM only then
          }
        terminate_at = Clock::time_point::max();
        terminating = true;
      }
      if (kill_at && now >= *kill_at)
        for (const Child& child : children_)
          if (child.running) kill(child.pid, SIGKILL);
      wait_for_child_exit(kSupervisePoll);
    }
    read_clock_report();
    read_agent_reports();
    if (failure == "interrupted") return failure;
    // An agent that failed by itself said why (its link never came up, say): its words, not
    // the clock's account of the exit.
    if (cause && !cause->report_text.empty())
      return failure + ": " + cause->report_text.substr(0, cause->report_text.find('\n'));
    const std::string clock_said = clock_reason();
    if (cause && !clock_said.empty()) {
      if (cause->name == "clock") return "the clock stopped the run: " + clock_said;
      if (WIFEXITED(cause->status)) return failure + ": " + clock_said;
    }
    if (!failure.empty()) return failure;
    if (!clock_said.empty()) return "the clock stopped the run: " + clock_said;
    return consequence;
  }

  int finish(std::string failure) {
    if (failure.empty()) failure = verify_files();
    finish_recording(failure);
    if (!failure.empty()) {
      log_line(std::string("consensus-launch: run failed: ") + failure);
      // Keep what the survivors wrote, for inspection, but only under a summary that says the
      // run failed and why; without one (the disk is full) the staging folder goes.
      try {
        if (runs_clock_) write_failed_run_summary(dir_, scenario_, failure);
        if (folder_) folder_->commit();
        log_line(std::string("consensus-launch: partial run folder: ") + out_);
      } catch (const std::exception& e) {
        log_line(std::string("consensus-launch: no run folder kept: ") + e.what());
      }
      return failure == "interrupted" ? exit_code::kInterrupted : exit_code::kFailure;
    }
    if (runs_clock_) {
      std::optional<RunSummary> summary;
      if (all_robots_here()) {
        try {
          summary = summarize_run(dir_, scenario_, "");
        } catch (const std::exception& e) {
          log_line(std::string("consensus-launch: run failed: ") + e.what() +
                   " (no run folder kept)");
          return exit_code::kFailure;
        }
      }
      if (folder_) folder_->commit();
      if (summary)
        std::cout << summary->one_line(scenario_) << "\n"
                  << "run folder: " << out_ << "\n";
      else
        std::cout << "launch: this host's part is done; the other hosts' files are not in " << out_
                  << ", so no summary was made here\n";
    } else {
      std::cout << "launch: robots " << robots_.size() << " done on " << options_.host << "\n";
    }
    return exit_code::kSuccess;
  }

 private:
  /// The config of the clock (`robot_id` 0) or of robot `robot_id`: a fixed participant index
  /// and only the peers it must match (dds-clock.xml, dds-robot-<id>.xml). The run's dds.xml
  /// (auto index, every index as a peer) stays for tools that join a run.
  std::string write_process_config(int robot_id) const {
    dds::NetworkConfig config = process_config(network_, scenario_, robot_id, ports_, multi_host_);
    const std::string process = robot_id == 0 ? "clock" : "robot-" + std::to_string(robot_id);
    if (options_.dds_trace)
      config.trace_file = fs::absolute(fs::path(dir_) / ("dds-trace-" + process + ".log")).string();
    const std::string file = (fs::path(dir_) / ("dds-" + process + ".xml")).string();
    write_text_file(file, dds::cyclone_xml(config));
    return file;
  }

  /// Every robot of the scenario wrote here: always for a local run, on one host of a
  /// multi-host run only if the hosts share the folder.
  bool all_robots_here() const {
    if (!multi_host_) return true;
    return std::all_of(scenario_.robots.begin(), scenario_.robots.end(), [&](const RobotSpec& r) {
      return fs::exists(fs::path(dir_) / robot_metrics_name(r.id));
    });
  }

  /// "" if every robot of this host (of the run, when all are here) left complete files; the
  /// first problem otherwise. Exit status 0 is not enough: a process may have been cut short
  /// in ways it could not report.
  std::string verify_files() const {
    std::vector<int> ids = robots_;
    if (multi_host_ && all_robots_here())
      for (const RobotSpec& r : scenario_.robots)
        if (std::find(ids.begin(), ids.end(), r.id) == ids.end()) ids.push_back(r.id);
    for (int id : ids) {
      const std::string problem = check_robot_files(dir_, scenario_, id);
      if (!problem.empty())
        return "robot " + std::to_string(id) + "'s files are incomplete: " + problem;
    }
    return "";
  }

  /// run.mcap and the live view (docs/recording.md), on the clock's host.
  void start_recording() {
    if (!scenario_.output.mcap && options_.live.empty()) return;
    recording::RunInfo info;
    info.writer = "consensus-launch";
    info.command_line = options_.command_line;
    if (multi_host_)
      for (const HostSpec& h : scenario_.hosts) info.hosts.push_back(h.name + " " + h.address);
    else
      info.hosts = {"localhost"};
    if (options_.realtime) {
      // The agents' t counts from the clock's common start instant, a little after this.
      info.time_base = recording::TimeBase::Wall;
      info.wall_start_ns = std::uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                             std::chrono::system_clock::now().time_since_epoch())
                                             .count());
    }
    std::vector<int> ids;
    for (const RobotSpec& r : scenario_.robots) ids.push_back(r.id);
    recording_.emplace(scenario_, dir_, ids, info, nullptr);
    if (!options_.live.empty()) {
      live::ServerOptions server;
      live::parse_listen_address(options_.live, server);
      server.name = "consensus-launch " + scenario_.name;
      live_.emplace(server, recording_->channels());
      recording_->set_live(&*live_);
      std::cout << "live view: ws://" << server.address << ":" << live_->port()
                << " (Foxglove WebSocket)" << std::endl;
    }
  }

  /// A recording that cannot be written stops, and the run fails at its end with the reason;
  /// the run itself is not disturbed.
  void record() {
    if (!recording_ || !recording_error_.empty()) return;
    try {
      recording_->poll();
    } catch (const std::exception& e) {
      recording_error_ = e.what();
    }
  }

  void finish_recording(std::string& failure) {
    if (!recording_) return;
    if (recording_error_.empty()) {
      try {
        recording_->finish(failure);
      } catch (const std::exception& e) {
        recording_error_ = e.what();
      }
    }
    if (!recording_error_.empty() && failure.empty())
      failure = "run.mcap could not be written: " + recording_error_;
  }

  /// Collects what the clock wrote to its report pipe so far.
  void read_clock_report() {
    if (clock_report_ < 0) return;
    char buffer[1024];
    while (true) {
      const ssize_t n = ::read(clock_report_, buffer, sizeof buffer);
      if (n > 0) {
        clock_report_text_.append(buffer, std::size_t(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n == 0) {  // the clock is gone: nothing more will come
        ::close(clock_report_);
        clock_report_ = -1;
      }
      return;
    }
  }

  /// Collects what the agents wrote to their report pipes so far (the first 4 kB each).
  void read_agent_reports() {
    for (Child& child : children_) {
      if (child.report < 0) continue;
      char buffer[1024];
      for (;;) {
        const ssize_t n = ::read(child.report, buffer, sizeof buffer);
        if (n > 0) {
          if (child.report_text.size() < 4096) child.report_text.append(buffer, std::size_t(n));
          continue;
        }
        if (n < 0 && errno == EINTR) continue;
        if (n == 0) close_fd(child.report);  // the agent is gone: nothing more will come
        break;
      }
    }
  }

  /// The clock's first reported reason, without its newline ("" if none).
  std::string clock_reason() const {
    return clock_report_text_.substr(0, clock_report_text_.find('\n'));
  }

  const LaunchOptions& options_;
  const Scenario& scenario_;
  const bool multi_host_;
  std::vector<int> robots_;
  bool runs_clock_ = false;
  std::uint64_t run_id_ = 0;
  std::uint32_t domain_id_ = 0;
  dds::NetworkConfig network_;
  ProcessPorts ports_;  ///< where the run's processes listen
  /// A local run's ports, held until the launcher ends (after its children are reaped).
  std::optional<PortReservation> reservation_;
  Timeouts timeouts_;  ///< options_.timeouts, the defaults scaled with the number of robots
  bool secure_ = false;
  std::string security_dir_;                                 ///< "" = plain run
  std::optional<security::RunSecurityFolder> run_security_;  ///< a new CA for this run only
  std::string out_;                                          ///< the run folder as named
  std::string dir_;  ///< where the files go now: out_, or its staging folder
  std::optional<RunFolder> folder_;
  std::vector<Child> children_;
  std::optional<live::FoxgloveServer> live_;  ///< --live; outlives nothing it is fed by
  std::optional<LaunchRecording> recording_;  ///< run.mcap, on the clock's host
  std::string recording_error_;               ///< why the recording stopped, "" while it runs
  int clock_report_ = -1;                     ///< read end of the clock's --report-fd pipe
  std::string clock_report_text_;
};

}  // namespace

int run_launch(const LaunchOptions& options) {
  install_stop_signals();
  const std::optional<Scenario> loaded =
      load_scenario_or_log(options.scenario_file, "consensus-launch", options.max_steps);
  if (!loaded) return exit_code::kBadInput;
  if (!preflight_gate(*loaded, options.ignore_check, "consensus-launch", options.realtime))
    return kPreflightRefused;
  try {  // --out, before anything starts: a folder that cannot be made or replaced is bad input
    const std::string out = options.out_dir.empty() ? "runs/" + loaded->name : options.out_dir;
    if (options.host.empty())
      check_run_target(out, options.overwrite);
    else
      check_run_folder_name(out);  // the hosts of a run share the folder, file by file
  } catch (const RunTargetRefused& e) {
    log_line(std::string("consensus-launch: ") + e.what());
    return exit_code::kBadInput;
  }
  if (options.realtime) {
    // Each agent asks for the same; what the host refuses is said here, once for all.
    realtime::HostRequest request;
    request.cpu = options.pin_cpus ? 0 : -1;
    const realtime::HostGrant host = realtime::probe_host_settings(request);
    for (const std::string& refused : host.refused)
      log_line("consensus-launch: real time: " + refused + "; the run goes on without it");
  }
  // No --host and hosts reached by ssh: this host starts, watches and gathers all of them.
  if (options.host.empty() && starts_hosts_over_ssh(*loaded)) return run_over_ssh(options, *loaded);
  Launch launch(options, *loaded);
  if (const std::optional<int> refused = launch.plan()) return *refused;
  try {
    launch.spawn();
    return launch.finish(launch.supervise());
  } catch (const std::exception& e) {
    log_line(std::string("consensus-launch: ") + e.what());
    return exit_code::kFailure;
  }
}

}  // namespace consensus::launcher
