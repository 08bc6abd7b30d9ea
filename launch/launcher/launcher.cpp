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
#include <functional>
#include <iostream>
#include <map>
#include <optional>
#include <random>
#include <variant>

#include "consensus/dds/config.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/live/foxglove_server.hpp"
#include "consensus/plant/link_key.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/run/window.hpp"
#include "consensus/scenario/preflight.hpp"
#include "launch_plan.hpp"
#include "remote_hosts.hpp"
#include "run_recording.hpp"
#include "security_material.hpp"
#include "supervision.hpp"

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
using run::ProcessPorts;
using run::require_room_for_run;
using run::resolve_window;
using run::robot_csv_name;
using run::robot_metrics_name;
using run::run_tag;
using run::RunFolder;
using run::RunSummary;
using run::RunTargetRefused;
using run::seconds_text;
using run::stop_requested;
using run::strip_trailing_slashes;
using run::summarize_run;
using run::tool_config;
using run::trace;
using run::TransportInfo;
using run::write_failed_run_summary;
using run::write_run_metadata;
using run::write_text_file;

namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

/// A pipe whose two ends are close-on-exec and above the descriptors children get (so a
/// dup2 onto kReportFd..kRobotPortFd never meets one of them).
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

/// The sibling programs sit next to this executable (build/bin and <prefix>/bin alike).
fs::path program_dir() { return fs::read_symlink("/proc/self/exe").parent_path(); }

// SIGCHLD stays blocked in the launcher, so that it waits for the next child exit with a
// timeout instead of sleeping a fixed period (the run ends when its last process does).
void block_child_exit_signal() {
  sigset_t child_exits;
  sigemptyset(&child_exits);
  sigaddset(&child_exits, SIGCHLD);
  sigprocmask(SIG_BLOCK, &child_exits, nullptr);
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

ExitStatus exit_status_of(int wait_status) {
  if (WIFSIGNALED(wait_status)) return ExitStatus::killed_by(WTERMSIG(wait_status));
  return ExitStatus::exited(WEXITSTATUS(wait_status));
}

/// Appends what is readable on the non-blocking `fd` to `text` (up to `limit` bytes kept);
/// closes `fd` at end of file (the writer is gone: nothing more will come).
void drain(int& fd, std::string& text, std::size_t limit) {
  if (fd < 0) return;
  char buffer[1024];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n > 0) {
      if (text.size() < limit) text.append(buffer, std::size_t(n));
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n == 0) close_fd(fd);
    return;
  }
}

/// Longest wait for a consensus-robot to report its port.
constexpr auto kRobotBoxStartTimeout = 10s;

/// The port a consensus-robot wrote to its --port-fd pipe (`fd`, the read end; closed here).
/// Throws if the robot exits first (then reaped), closes the pipe without a port, or does not
/// report within `timeout`.
std::string await_port(int fd, SupervisedChild& robot, std::chrono::milliseconds timeout) {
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
  if (waitpid(pid_t(robot.pid), &status, closed ? 0 : WNOHANG) == pid_t(robot.pid)) {
    robot.running = false;
    robot.status = exit_status_of(status);
    throw std::runtime_error(describe_exit(robot) + " before it reported its port");
  }
  if (!text.empty())
    throw std::runtime_error(robot.name + " reported no valid port: '" + port + "'");
  throw std::runtime_error(
      robot.name + " reported no port within " +
      seconds_text(std::chrono::duration_cast<std::chrono::milliseconds>(timeout)));
}

/// The real process table: children started with posix_spawn, their report pipes, waitpid
/// and signals, the steady clock.
class OsProcessTable final : public ProcessTable {
 public:
  explicit OsProcessTable(std::function<void()> each_turn) : each_turn_(std::move(each_turn)) {}
  OsProcessTable(const OsProcessTable&) = delete;
  OsProcessTable& operator=(const OsProcessTable&) = delete;
  ~OsProcessTable() override {
    for (int& fd : report_fds_) close_fd(fd);
    for (int& fd : port_fds_) close_fd(fd);
    for (auto& [id, key] : link_keys_) key.fill(0);
  }

  std::vector<SupervisedChild>& children() { return children_; }

  // ---- ProcessTable
  void start(const PlannedProcess& planned, const std::vector<std::string>& argv) override {
    if (!fs::exists(argv[0]))
      throw std::runtime_error("cannot find " + fs::path(argv[0]).filename().string() +
                               " next to " + fs::path(argv[0]).parent_path().string());
    if (!planned.config_file.empty()) write_text_file(planned.config_file, planned.config_text);
    std::vector<std::pair<int, int>> inherit;
    int key_fd = -1;
    Pipe port, report;
    auto close_all = [&] {
      close_fd(key_fd);
      close_fd(port.read);
      close_fd(port.write);
      close_fd(report.read);
      close_fd(report.write);
    };
    try {
      if (planned.link_key_pipe) {
        // A fresh key for each consensus-robot, and the same to its agent; then forgotten.
        if (planned.kind == PlannedProcess::Kind::RobotStandIn)
          link_keys_[planned.robot_id] = plant::generate_link_key();
        key_fd = key_pipe(link_keys_.at(planned.robot_id));
        inherit.emplace_back(key_fd, kLinkKeyFd);
      }
      if (planned.port_pipe) {
        port = make_pipe();
        inherit.emplace_back(port.write, kRobotPortFd);
      }
      if (planned.report_pipe) {
        report = make_pipe();
        fcntl(report.read, F_SETFL, O_NONBLOCK);
        // A full pipe never stalls the clock: its write end is non-blocking too.
        if (planned.kind == PlannedProcess::Kind::Clock) fcntl(report.write, F_SETFL, O_NONBLOCK);
        inherit.emplace_back(report.write, kReportFd);
      }
      const pid_t pid = launcher::spawn(planned.name, argv, inherit);
      children_.push_back(SupervisedChild{planned.name, long(pid), true, {}});
      report_fds_.push_back(report.read);
      report.read = -1;  // owned by the table now
      reports_.emplace_back();
      port_fds_.push_back(port.read);
      port.read = -1;
      if (planned.kind == PlannedProcess::Kind::Clock) clock_ = children_.size() - 1;
      if (planned.kind == PlannedProcess::Kind::Agent && planned.link_key_pipe)
        forget_key(planned.robot_id);
    } catch (...) {
      close_all();
      throw;
    }
    close_fd(key_fd);
    close_fd(report.write);
    close_fd(port.write);  // the robot holds the only write end: end of file when it exits
  }
  std::string reported_address(std::size_t child) override {
    const int fd = port_fds_.at(child);
    port_fds_[child] = -1;  // await_port closes it
    return "127.0.0.1:" + await_port(fd, children_.at(child), kRobotBoxStartTimeout);
  }
  std::optional<Exit> reap() override {
    for (;;) {
      int status = 0;
      const pid_t pid = waitpid(-1, &status, WNOHANG);
      if (pid <= 0) return std::nullopt;
      for (std::size_t i = 0; i < children_.size(); ++i)
        if (children_[i].running && pid_t(children_[i].pid) == pid)
          return Exit{i, exit_status_of(status)};
    }
  }
  void wait(std::chrono::milliseconds timeout) override {
    sigset_t child_exits;
    sigemptyset(&child_exits);
    sigaddset(&child_exits, SIGCHLD);
    const timespec limit{0, long(std::chrono::nanoseconds(timeout).count())};
    sigtimedwait(&child_exits, nullptr, &limit);  // EINTR (Ctrl-C) and EAGAIN are fine
  }
  void terminate(std::size_t child) override {
    ::kill(pid_t(children_[child].pid), SIGTERM);
    ::kill(pid_t(children_[child].pid), SIGCONT);
  }
  void kill(std::size_t child) override { ::kill(pid_t(children_[child].pid), SIGKILL); }
  Clock::time_point now() override { return Clock::now(); }
  bool interrupted() override { return stop_requested.load(); }
  void read_reports() override {
    // The clock's whole account; the first 4 kB of each agent's.
    for (std::size_t i = 0; i < children_.size(); ++i)
      drain(report_fds_[i], reports_[i], clock_ && *clock_ == i ? SIZE_MAX : 4096);
  }
  void service() override {
    if (each_turn_) each_turn_();
  }
  std::string clock_report() const override { return clock_ ? reports_[*clock_] : ""; }
  std::string report(std::size_t child) const override {
    return clock_ && *clock_ == child ? "" : reports_[child];
  }

 private:
  void forget_key(int robot_id) {
    link_keys_.at(robot_id).fill(0);
    link_keys_.erase(robot_id);
  }

  std::function<void()> each_turn_;
  std::vector<SupervisedChild> children_;
  std::vector<int> report_fds_;       ///< read ends of the children's report pipes, -1 if none
  std::vector<std::string> reports_;  ///< what each wrote there so far
  std::optional<std::size_t> clock_;  ///< the clock's index, if it runs here
  std::vector<int> port_fds_;         ///< a consensus-robot's port pipe until it reported
  std::map<int, plant::LinkKey> link_keys_;  ///< a consensus-robot's key until its agent has it
};

/// One launch in its phases: plan (launch_plan.hpp: which processes, run identity, DDS
/// config), spawn (run folder, config files, the children in an OsProcessTable), supervise
/// (supervision.hpp: until every child exited; the first failure stops everything), finish
/// (summary or partial folder, exit code).
class Launch {
 public:
  Launch(const LaunchOptions& options, const Scenario& scenario)
      : options_(options),
        scenario_(scenario),
        multi_host_(!options.host.empty()),
        table_([this] { record(); }) {}

  /// Returns an exit code if the scenario has nothing to run here.
  std::optional<int> plan() {
    std::random_device random;
    const std::uint64_t random_id = (std::uint64_t(random()) << 32 | random()) | 1;
    std::variant<RunPlan, PlanRefusal> planned = plan_run(options_, scenario_, random_id);
    if (const PlanRefusal* refused = std::get_if<PlanRefusal>(&planned)) {
      log_line(refused->message);
      return refused->exit_code;
    }
    plan_ = std::get<RunPlan>(std::move(planned));
    // Every process listens on fixed ports: a local run reserves a block of its own (held
    // until the launcher ends), a multi-host run uses fixed indices in its domain.
    if (!multi_host_) {
      try {
        reservation_.emplace(2 * (int(scenario_.robots.size()) + 1), plan_.run_id);
      } catch (const std::runtime_error& e) {
        log_line(std::string("consensus-launch: ") + e.what());
        return exit_code::kFailure;
      }
    }
    ports_ =
        ProcessPorts(scenario_, plan_.domain_id,
                     reservation_ ? std::optional<int>(reservation_->first_port()) : std::nullopt);
    return std::nullopt;
  }

  /// A secure run's material: the given folder, checked, or a new CA for this run, outside
  /// the run folder. Fails closed: anything missing throws, and the run does not start.
  void prepare_security() {
    if (!plan_.secure) return;
    const auto t0 = Clock::now();
    if (plan_.security_dir.empty()) {
      std::vector<std::string> orphans;
      run_security_.emplace(scenario_, orphans);
      for (const std::string& orphan : orphans)
        log_line("consensus-launch: removed the security material of a killed launch: " + orphan);
      plan_.security_dir = run_security_->path();
    } else {
      plan_.security_dir = fs::absolute(plan_.security_dir).string();
      std::vector<std::string> participants;
      if (plan_.runs_clock) participants.push_back(dds::clock_participant());
      for (int id : plan_.robots) participants.push_back(dds::robot_participant(id));
      const std::string problem =
          security::check_security_folder(scenario_, plan_.security_dir, participants);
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
      for (int id : plan_.robots)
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
    write_text_file(config_file,
                    dds::cyclone_xml(multi_host_ ? plan_.network
                                                 : tool_config(plan_.network, scenario_, ports_)));
    if (plan_.runs_clock)
      write_run_metadata(dir_, scenario_, options_.command_line,
                         TransportInfo{plan_.network.tag, plan_.domain_id});

    if (plan_.runs_clock) start_recording();
    ProcessContext context;
    context.program_dir = program_dir().string();
    context.run_dir = dir_;
    context.parent_pid = long(::getpid());
    context.cpu_count = sysconf(_SC_NPROCESSORS_ONLN);
    context.ports = ports_;
    const std::vector<PlannedProcess> processes =
        plan_processes(options_, scenario_, plan_, context);
    block_child_exit_signal();
    // Nothing of the run folder may go while a started process still reads its dds.xml:
    // a failed start stops them all and waits for them first.
    const std::string no_folder = folder_ ? ", no run folder kept" : "";
    std::vector<std::string> killed;
    auto log_killed = [&] {
      for (const std::string& k : killed) log_line("consensus-launch: " + k);
    };
    try {
      start_all(processes, table_.children(), table_, SupervisionRules{}, killed);
    } catch (const std::exception& e) {
      log_killed();
      throw std::runtime_error(e.what() + no_folder);
    }
    const std::string window = std::to_string(resolve_window(scenario_, options_.window));
    std::cout << "launch: run " << run_tag(plan_.run_id) << ": "
              << (plan_.runs_clock ? "clock + " : "") << plan_.robots.size() << " robot process(es)"
              << (multi_host_ ? " on " + options_.host : "") << (plan_.secure ? ", secure" : "")
              << (options_.realtime ? ", real time" : ", window " + window + " steps")
              << ", run folder " << out_ << std::endl;
    try {
      if (recording_)
        recording_->start(std::to_string(table_.children().size()) + " processes, run " +
                          run_tag(plan_.run_id));
    } catch (const std::exception& e) {
      const std::string why =
          stop_after_failed_start(table_.children(), table_, SupervisionRules{}, e.what(), killed);
      log_killed();
      throw std::runtime_error(why + no_folder);
    }
  }

  /// Waits until every child exited; returns why the run failed ("" if it did not), by the
  /// rules of supervise() in supervision.hpp.
  std::string supervise() {
    SupervisionRules rules;
    rules.limit = run_time_limit(options_.timeout, scenario_.horizon());
    trace("spawned");
    const SupervisionResult result = launcher::supervise(table_.children(), table_, rules);
    for (const std::string& killed : result.killed) log_line("consensus-launch: " + killed);
    return result.failure;
  }

  int finish(std::string failure) {
    if (failure.empty()) failure = verify_files();
    finish_recording(failure);
    if (!failure.empty()) {
      log_line(std::string("consensus-launch: run failed: ") + failure);
      // Keep what the survivors wrote, for inspection, but only under a summary that says the
      // run failed and why; without one (the disk is full) the staging folder goes.
      try {
        if (plan_.runs_clock) write_failed_run_summary(dir_, scenario_, failure);
        if (folder_) folder_->commit();
        log_line(std::string("consensus-launch: partial run folder: ") + out_);
      } catch (const std::exception& e) {
        log_line(std::string("consensus-launch: no run folder kept: ") + e.what());
      }
      return launch_exit_code(failure);
    }
    if (plan_.runs_clock) {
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
      std::cout << "launch: robots " << plan_.robots.size() << " done on " << options_.host << "\n";
    }
    return exit_code::kSuccess;
  }

 private:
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
    std::vector<int> ids = plan_.robots;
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
      info.log_clock = recording::LogClock::Wall;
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

  const LaunchOptions& options_;
  const Scenario& scenario_;
  const bool multi_host_;
  RunPlan plan_;        ///< which processes run here, the run's identity and DDS base config
  ProcessPorts ports_;  ///< where the run's processes listen
  /// A local run's ports, held until the launcher ends (after its children are reaped).
  std::optional<PortReservation> reservation_;
  std::optional<security::RunSecurityFolder> run_security_;  ///< a new CA for this run only
  std::string out_;                                          ///< the run folder as named
  std::string dir_;  ///< where the files go now: out_, or its staging folder
  std::optional<RunFolder> folder_;
  std::optional<live::FoxgloveServer> live_;  ///< --live; outlives nothing it is fed by
  std::optional<LaunchRecording> recording_;  ///< run.mcap, on the clock's host
  std::string recording_error_;               ///< why the recording stopped, "" while it runs
  OsProcessTable table_;                      ///< the children, last: it records into recording_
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
