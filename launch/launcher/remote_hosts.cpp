// Multi-host runs over SSH (docs/architecture.md, "Several machines"): the pre-flight, the
// parts' start, the watch over all of them, and the gathering of their files. The system's
// OpenSSH client does every connection (BatchMode, the user's agent, config and known_hosts;
// host keys are always checked), so there is no SSH library and no password prompt.
#include "remote_hosts.hpp"

#include <elf.h>
#include <fcntl.h>
#include <link.h>
#include <openssl/evp.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <sstream>
#include <thread>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/run/window.hpp"

using consensus::scenario::HostSpec;
using consensus::scenario::kDefaultMaxSteps;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;

namespace fs = std::filesystem;

namespace consensus::launcher {

using run::check_robot_files;
using run::log_line;
using run::require_room_for_run;
using run::run_size_bound;
using run::run_tag;
using run::RunFolder;
using run::RunSummary;
using run::seconds_text;
using run::stop_requested;
using run::strip_trailing_slashes;
using run::summarize_run;
using run::write_failed_run_summary;
using run::write_text_file;

namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

constexpr const char* kScenarioHeader = "consensus-scenario ";
constexpr const char* kDoneMarker = "consensus-part-done ";
/// Longest scenario text accepted on a part's stdin.
constexpr std::size_t kMaxScenarioBytes = 16u << 20;
/// A part that does not receive its scenario within this long gives up.
constexpr auto kScenarioReadTimeout = 30s;
/// Every host's pre-flight together, connection included.
constexpr auto kPreflightTimeout = 20s;
/// ssh: give up connecting after this long; a connection silent for kAliveInterval *
/// kAliveCount seconds is dead (ssh exits 255 saying so). These make "stops answering" a
/// failure within a few seconds.
constexpr int kConnectTimeoutS = 5;
constexpr int kAliveIntervalS = 1;
constexpr int kAliveCount = 3;
/// After one host failed, a lost connection found this soon afterwards is the true cause:
/// a host cut off from the network first shows up as robots the clock no longer hears.
constexpr auto kConnectionGrace =
    Clock::duration(std::chrono::seconds(kAliveIntervalS) * (kAliveCount + 2));
/// After "stop", a part has this long to end and send its files before it is cut off.
constexpr auto kStopLimit = 25s;
/// The launcher sends each part "alive" this often; a part that hears nothing for
/// kLauncherSilence takes its launcher for gone (a dead link ends no TCP connection by itself,
/// and sshd's own keepalive is off by default) and ends everything it started.
constexpr auto kAlivePeriod = 1s;
constexpr auto kLauncherSilence = 6s;

#ifndef CONSENSUS_VERSION
#define CONSENSUS_VERSION "unknown"
#endif

std::string hex(const unsigned char* data, std::size_t size) {
  static const char digits[] = "0123456789abcdef";
  std::string text;
  for (std::size_t i = 0; i < size; ++i) {
    text += digits[data[i] >> 4];
    text += digits[data[i] & 15];
  }
  return text;
}

std::string sha256_hex(const std::string& text) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  if (!EVP_Digest(text.data(), text.size(), digest, &size, EVP_sha256(), nullptr))
    throw std::runtime_error("SHA-256 failed");
  return hex(digest, size);
}

/// The GNU build-id note of the main program ("" if it was linked without one).
std::string own_build_id() {
  std::string id;
  dl_iterate_phdr(
      [](dl_phdr_info* info, std::size_t, void* out) -> int {
        // The first object is the main program.
        for (int i = 0; i < info->dlpi_phnum; ++i) {
          const ElfW(Phdr)& ph = info->dlpi_phdr[i];
          if (ph.p_type != PT_NOTE) continue;
          const auto* p = reinterpret_cast<const unsigned char*>(info->dlpi_addr + ph.p_vaddr);
          const unsigned char* end = p + ph.p_memsz;
          while (p + sizeof(ElfW(Nhdr)) <= end) {
            const auto* note = reinterpret_cast<const ElfW(Nhdr)*>(p);
            const unsigned char* name = p + sizeof(ElfW(Nhdr));
            const unsigned char* desc = name + ((note->n_namesz + 3) & ~3u);
            if (note->n_type == NT_GNU_BUILD_ID && note->n_namesz == 4 &&
                std::memcmp(name, "GNU", 4) == 0) {
              *static_cast<std::string*>(out) = hex(desc, note->n_descsz);
              return 1;
            }
            p = desc + ((note->n_descsz + 3) & ~3u);
          }
        }
        return 1;
      },
      &id);
  return id;
}

/// One word for the remote shell (ssh joins its command's words with blanks).
std::string shell_word(const std::string& word) {
  std::string quoted = "'";
  for (char c : word) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

std::string host_label(const HostSpec& host) { return host.name + " (" + host.address + ")"; }

void set_nonblocking(int fd) { fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK); }

void write_all(int fd, const std::string& text) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) {
      pollfd p{fd, POLLOUT, 0};
      ::poll(&p, 1, 100);
      continue;
    }
    if (n <= 0) return;  // the reader is gone: its end is noticed where it is read
    done += std::size_t(n);
  }
}

/// A child with pipes: `in` (its stdin, -1 = /dev/null), `out` and `err` (-1 = inherited).
struct Piped {
  pid_t pid = -1;
  int in = -1, out = -1, err = -1;
};

/// posix_spawnp in its own process group (a Ctrl-C reaches the launcher only, which ends the
/// run in order), default signal handling, the parent's pipe ends closed in the child.
Piped spawn_piped(const std::vector<std::string>& argv, bool with_stdin, bool capture_out,
                  bool capture_err, int stdin_fd = -1) {
  int in[2] = {-1, -1}, out[2] = {-1, -1}, err[2] = {-1, -1};
  auto make = [](int ends[2]) {
    if (pipe2(ends, O_CLOEXEC) != 0)
      throw std::runtime_error(std::string("cannot create a pipe: ") + std::strerror(errno));
  };
  if (with_stdin) make(in);
  if (capture_out) make(out);
  if (capture_err) make(err);
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  if (with_stdin)
    posix_spawn_file_actions_adddup2(&files, in[0], STDIN_FILENO);
  else if (stdin_fd >= 0)
    posix_spawn_file_actions_adddup2(&files, stdin_fd, STDIN_FILENO);
  else
    posix_spawn_file_actions_addopen(&files, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  if (capture_out) posix_spawn_file_actions_adddup2(&files, out[1], STDOUT_FILENO);
  if (capture_err) posix_spawn_file_actions_adddup2(&files, err[1], STDERR_FILENO);
  posix_spawnattr_t attributes;
  posix_spawnattr_init(&attributes);
  sigset_t defaults, none;
  sigemptyset(&defaults);
  sigaddset(&defaults, SIGINT);
  sigaddset(&defaults, SIGTERM);
  sigaddset(&defaults, SIGPIPE);
  sigemptyset(&none);
  posix_spawnattr_setflags(&attributes,
                           POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETSIGMASK);
  posix_spawnattr_setpgroup(&attributes, 0);
  posix_spawnattr_setsigdefault(&attributes, &defaults);
  posix_spawnattr_setsigmask(&attributes, &none);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  Piped child;
  const int error = posix_spawnp(&child.pid, args[0], &files, &attributes, args.data(), environ);
  posix_spawn_file_actions_destroy(&files);
  posix_spawnattr_destroy(&attributes);
  for (int fd : {in[0], out[1], err[1]})
    if (fd >= 0) ::close(fd);
  child.in = in[1];
  child.out = out[0];
  child.err = err[0];
  if (error != 0) {
    for (int fd : {child.in, child.out, child.err})
      if (fd >= 0) ::close(fd);
    throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(error));
  }
  if (child.out >= 0) set_nonblocking(child.out);
  if (child.err >= 0) set_nonblocking(child.err);
  return child;
}

/// The ssh command line to `host`, up to (not including) the remote command.
std::vector<std::string> ssh_argv(const LaunchOptions& options, const HostSpec& host) {
  std::vector<std::string> argv = {"ssh"};
  if (!options.ssh_config.empty()) {
    argv.push_back("-F");
    argv.push_back(options.ssh_config);
  }
  for (const std::string& o :
       {std::string("BatchMode=yes"), "ConnectTimeout=" + std::to_string(kConnectTimeoutS),
        "ServerAliveInterval=" + std::to_string(kAliveIntervalS),
        "ServerAliveCountMax=" + std::to_string(kAliveCount)}) {
    argv.push_back("-o");
    argv.push_back(o);
  }
  // No terminal (the part's output is a stream), no escape character (a tar stream may hold
  // "~."), destination last so nothing after it is read as an option.
  argv.insert(argv.end(), {"-T", "-e", "none", "--", host.ssh});
  return argv;
}

fs::path own_prefix() { return fs::read_symlink("/proc/self/exe").parent_path().parent_path(); }

std::string remote_program(const HostSpec& host) {
  return ((host.prefix.empty() ? own_prefix() : fs::path(host.prefix)) / "bin/consensus-launch")
      .string();
}

std::string scenario_message(const std::string& text) {
  return kScenarioHeader + std::to_string(text.size()) + "\n" + text;
}

/// Reads "consensus-scenario <bytes>\n<text>" from fd 0; "" and a reason on failure.
std::optional<std::string> read_scenario_from_stdin(std::string& problem) {
  const auto deadline = Clock::now() + kScenarioReadTimeout;
  std::string data;
  std::optional<std::size_t> expected;
  std::size_t body = 0;
  while (true) {
    if (!expected) {
      const std::size_t newline = data.find('\n');
      if (newline != std::string::npos) {
        const std::string header = data.substr(0, newline);
        char* end = nullptr;
        const std::string digits = header.substr(std::min(header.size(), strlen(kScenarioHeader)));
        const unsigned long long n = std::strtoull(digits.c_str(), &end, 10);
        if (header.rfind(kScenarioHeader, 0) != 0 || digits.empty() || *end != '\0' ||
            n > kMaxScenarioBytes) {
          problem = "expected '" + std::string(kScenarioHeader) + "<bytes>' on stdin";
          return std::nullopt;
        }
        expected = std::size_t(n);
        body = newline + 1;
      } else if (data.size() > 64) {
        problem = "expected '" + std::string(kScenarioHeader) + "<bytes>' on stdin";
        return std::nullopt;
      }
    }
    if (expected && data.size() >= body + *expected) {
      // One byte at a time past the header would be slow; reads stop at the scenario's end
      // because the launcher sends nothing else before the part reports.
      return data.substr(body, *expected);
    }
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) {
      problem = "no scenario on stdin within " + seconds_text(kScenarioReadTimeout);
      return std::nullopt;
    }
    pollfd p{STDIN_FILENO, POLLIN, 0};
    if (::poll(&p, 1, int(left.count())) <= 0) continue;
    char buffer[65536];
    const std::size_t want = expected ? std::min(sizeof buffer, body + *expected - data.size()) : 1;
    const ssize_t n = ::read(STDIN_FILENO, buffer, want);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      problem = "stdin closed before the whole scenario arrived";
      return std::nullopt;
    }
    data.append(buffer, std::size_t(n));
  }
}

void ignore_broken_pipes() {
  // A handler, not SIG_IGN: handlers are reset on exec, so children keep the default.
  struct sigaction action {};
  action.sa_handler = [](int) {};
  sigemptyset(&action.sa_mask);
  sigaction(SIGPIPE, &action, nullptr);
}

fs::path temporary_root() {
  const char* tmp = std::getenv("TMPDIR");
  return tmp && *tmp ? fs::path(tmp) : fs::path("/tmp");
}

/// A part's folder names its owner (the part's pid in `owner`). One killed with SIGKILL cannot
/// remove its folder, so every part and pre-flight on the host removes those of dead owners.
std::vector<std::string> remove_dead_parts() {
  std::vector<std::string> removed;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(temporary_root(), error)) {
    const std::string name = entry.path().filename().string();
    struct stat info {};
    if (name.rfind("consensus-part-", 0) != 0 || ::lstat(entry.path().c_str(), &info) != 0 ||
        !S_ISDIR(info.st_mode) || info.st_uid != ::getuid())
      continue;
    long owner = 0;
    std::ifstream(entry.path() / "owner") >> owner;
    // No owner yet: a part that is just starting, unless the folder is old.
    const bool orphan = owner <= 0 ? ::time(nullptr) - info.st_mtime > 60
                                   : ::kill(pid_t(owner), 0) != 0 && errno == ESRCH;
    if (orphan) {
      std::error_code ignored;
      fs::remove_all(entry.path(), ignored);
      removed.push_back(entry.path().string());
    }
  }
  return removed;
}

// ---------------------------------------------------------------------------------------------
// The launcher's side.

/// One host's part as the launcher sees it: the ssh client (or, for the clock's host, a local
/// consensus-launch --remote) and what came back.
struct Part {
  const HostSpec* host = nullptr;
  bool local = false;
  Piped child;
  bool exited = false;
  int status = 0;
  std::string out_buffer, err_buffer;
  std::vector<std::string> err_tail;  ///< its last stderr lines (ssh's own reasons are there)
  std::string run_failed;             ///< its launcher's "run failed: ..." reason
  std::optional<int> code;            ///< from the done marker
  bool stop_sent = false;
  // Gathering: after the done marker, stdout is a tar stream into `unpack`.
  Piped tar;
  bool tar_exited = false;
  int tar_status = 0;
  fs::path unpack;
  std::ofstream log;
  bool finished() const {
    return exited && child.out < 0 && child.err < 0 && (tar.pid < 0 || tar_exited);
  }
};

struct Failure {
  std::string host;
  std::string reason;
  bool connection = false;  ///< the connection or the part's launcher itself went away
  Clock::time_point at;
};

std::string describe_status(int status) {
  if (WIFSIGNALED(status)) return "killed by signal " + std::to_string(WTERMSIG(status));
  return "status " + std::to_string(WEXITSTATUS(status));
}

/// Checks every ssh host at once: reachable, same build, scenario intact, room on disk.
std::vector<std::string> preflight(const LaunchOptions& options, const Scenario& scenario,
                                   const std::vector<const HostSpec*>& hosts) {
  const std::string here = build_identity();
  const std::string hash = sha256_hex(scenario.source_text);
  struct Probe {
    const HostSpec* host;
    Piped child;
    std::string out, err;
    bool exited = false;
    int status = 0;
  };
  std::vector<Probe> probes;
  for (const HostSpec* host : hosts) {
    std::vector<std::string> argv = ssh_argv(options, *host);
    argv.push_back(shell_word(remote_program(*host)) + " --remote-preflight");
    probes.push_back(Probe{host, spawn_piped(argv, true, true, true), "", "", false, 0});
    write_all(probes.back().child.in, scenario_message(scenario.source_text));
    ::close(probes.back().child.in);
    probes.back().child.in = -1;
  }
  const auto deadline = Clock::now() + kPreflightTimeout;
  auto open = [&] {
    return std::any_of(probes.begin(), probes.end(), [](const Probe& p) {
      return !p.exited || p.child.out >= 0 || p.child.err >= 0;
    });
  };
  while (open() && Clock::now() < deadline) {
    std::vector<pollfd> fds;
    for (const Probe& p : probes)
      for (int fd : {p.child.out, p.child.err})
        if (fd >= 0) fds.push_back(pollfd{fd, POLLIN, 0});
    ::poll(fds.data(), fds.size(), 50);
    for (Probe& p : probes) {
      for (int* fd : {&p.child.out, &p.child.err}) {
        if (*fd < 0) continue;
        char buffer[4096];
        const ssize_t n = ::read(*fd, buffer, sizeof buffer);
        if (n > 0)
          (fd == &p.child.out ? p.out : p.err).append(buffer, std::size_t(n));
        else if (n == 0 || (errno != EAGAIN && errno != EINTR)) {
          ::close(*fd);
          *fd = -1;
        }
      }
      if (!p.exited && waitpid(p.child.pid, &p.status, WNOHANG) == p.child.pid) p.exited = true;
    }
  }
  std::vector<std::string> refusals;
  const std::int64_t total_robots = std::int64_t(scenario.robots.size());
  for (Probe& p : probes) {
    const std::string who = "host " + host_label(*p.host) + ": ";
    if (!p.exited) {
      kill(p.child.pid, SIGKILL);
      waitpid(p.child.pid, &p.status, 0);
      refusals.push_back(who + "no answer over ssh within " + seconds_text(kPreflightTimeout));
      continue;
    }
    for (int fd : {p.child.out, p.child.err})
      if (fd >= 0) ::close(fd);
    std::map<std::string, std::string> said;
    std::istringstream lines(p.out);
    for (std::string line; std::getline(lines, line);) {
      const std::size_t colon = line.find(": ");
      if (colon == std::string::npos) continue;
      if (line.substr(0, colon) == "removed-dead-part")
        log_line("consensus-launch: pre-flight: host " + host_label(*p.host) +
                 ": removed the folder of a killed part: " + line.substr(colon + 2));
      else
        said[line.substr(0, colon)] = line.substr(colon + 2);
    }
    std::string last_err;
    std::istringstream errs(p.err);
    for (std::string line; std::getline(errs, line);)
      if (!line.empty()) last_err = line;
    if (WIFEXITED(p.status) && WEXITSTATUS(p.status) == 255 && said.empty()) {
      refusals.push_back(who + "cannot reach it with ssh " + p.host->ssh + ": " +
                         (last_err.empty() ? "ssh exited with status 255" : last_err));
      continue;
    }
    if (!said.count("identity")) {
      refusals.push_back(who + "no consensus-launch answered at " + remote_program(*p.host) + " (" +
                         describe_status(p.status) + (last_err.empty() ? "" : ": " + last_err) +
                         ")");
      continue;
    }
    if (said["identity"] != here) {
      refusals.push_back(who + said["identity"] + " there, " + here + " here");
      continue;
    }
    if (said["scenario-sha256"] != hash) {
      refusals.push_back(who + "the scenario arrived changed (SHA-256 " + said["scenario-sha256"] +
                         " there, " + hash + " here)");
      continue;
    }
    const std::int64_t share =
        std::count_if(scenario.robots.begin(), scenario.robots.end(),
                      [&](const RobotSpec& r) { return r.host == p.host->name; });
    const double needed =
        double(run_size_bound(scenario)) * double(share + 1) / double(total_robots + 1);
    const double free_bytes = std::strtod(said["free-bytes"].c_str(), nullptr);
    if (free_bytes < needed) {
      char text[160];
      std::snprintf(text, sizeof text, "%.1f MB free in %s, its share of the run needs %.1f MB",
                    free_bytes / 1e6, said["folder"].c_str(), needed / 1e6);
      refusals.push_back(who + text);
    }
  }
  return refusals;
}

/// Moves the parts' files into `dir`: the clock host's first, so that files every host writes
/// (the run's metadata) are the clock's; robot files are each host's own.
void merge_parts(const fs::path& dir, std::vector<Part>& parts, const std::string& clock_host) {
  std::stable_sort(parts.begin(), parts.end(), [&](const Part& a, const Part& b) {
    return (a.host->name == clock_host) > (b.host->name == clock_host);
  });
  for (Part& part : parts) {
    if (part.unpack.empty() || !fs::exists(part.unpack)) continue;
    for (const fs::directory_entry& entry : fs::directory_iterator(part.unpack)) {
      const fs::path target = dir / entry.path().filename();
      if (!fs::exists(target)) fs::rename(entry.path(), target);
    }
    fs::remove_all(part.unpack);
  }
}

void add_hosts_to_summary(const fs::path& dir, const Scenario& scenario,
                          const std::vector<Part>& parts, const std::optional<Failure>& failure,
                          std::uint64_t run_id) {
  const fs::path file = dir / "summary.json";
  nlohmann::ordered_json summary;
  {
    std::ifstream in(file);
    if (!in) return;
    summary = nlohmann::ordered_json::parse(in);
  }
  nlohmann::ordered_json hosts = nlohmann::ordered_json::array();
  for (const HostSpec& host : scenario.hosts) {
    nlohmann::ordered_json h;
    h["name"] = host.name;
    h["address"] = host.address;
    h["ssh"] = host.ssh;
    h["clock"] = host.name == scenario.clock_host;
    std::vector<int> robots;
    for (const RobotSpec& r : scenario.robots)
      if (r.host == host.name) robots.push_back(r.id);
    h["robots"] = robots;
    for (const Part& part : parts)
      if (part.host == &host) {
        h["status"] = part.code && *part.code == 0 ? "completed" : "failed";
        if (part.code) h["exit_code"] = *part.code;
        if (!part.run_failed.empty()) h["failure"] = part.run_failed;
        h["files_gathered"] = part.tar.pid >= 0 && part.tar_exited && WIFEXITED(part.tar_status) &&
                              WEXITSTATUS(part.tar_status) == 0;
      }
    hosts.push_back(h);
  }
  summary["run_id"] = run_tag(run_id);
  summary["hosts"] = hosts;
  if (failure) summary["failed_host"] = failure->host;
  write_text_file((dir / "summary.json.tmp").string(), summary.dump(2) + "\n");
  fs::rename(dir / "summary.json.tmp", file);
}

class OverSsh {
 public:
  OverSsh(const LaunchOptions& options, const Scenario& scenario)
      : options_(options), scenario_(scenario), started_(Clock::now()) {}

  int run() {
    if (const std::string refusal = refusal_of_scenario(); !refusal.empty()) {
      log_line("consensus-launch: " + refusal);
      return exit_code::kBadInput;
    }
    run_id_ = options_.run_id;
    if (run_id_ == 0) {
      std::random_device random;
      run_id_ = ((std::uint64_t(random()) << 32 | random()) | 1) & ((1ull << 53) - 1);
    }
    std::vector<const HostSpec*> remote;
    for (const HostSpec& host : scenario_.hosts)
      if (host.name != scenario_.clock_host) remote.push_back(&host);
    const auto t0 = Clock::now();
    const std::vector<std::string> refusals = preflight(options_, scenario_, remote);
    for (const std::string& r : refusals) log_line("consensus-launch: pre-flight: " + r);
    if (!refusals.empty()) {
      log_line("consensus-launch: nothing was started (" + std::to_string(refusals.size()) +
               " of " + std::to_string(remote.size()) + " host(s) refused)");
      return exit_code::kFailure;
    }
    std::cout << "launch: pre-flight of " << remote.size() << " ssh host(s) passed in "
              << seconds_text(
                     std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0))
              << " (" << build_identity() << ")" << std::endl;

    const std::string out = strip_trailing_slashes(
        options_.out_dir.empty() ? "runs/" + scenario_.name : options_.out_dir);
    require_room_for_run(scenario_, out);
    const auto parent = fs::path(out).parent_path();
    if (!parent.empty()) fs::create_directories(parent);
    RunFolder folder(out, options_.overwrite);
    dir_ = folder.staging();
    for (const std::string& stale : folder.stale_partials())
      log_line("consensus-launch: found " + stale);

    for (const HostSpec& host : scenario_.hosts) start_part(host);
    std::cout << "launch: run " << run_tag(run_id_) << " over " << parts_.size()
              << " host(s), clock on " << scenario_.clock_host << ", run folder " << out
              << std::endl;
    watch();
    return finish(folder, out);
  }

 private:
  std::string refusal_of_scenario() const {
    if (options_.realtime)
      return "real time over several hosts needs their clock offsets measured and bounded, "
             "which consensus-launch does not do yet: run real time on one host "
             "(docs/hardware.md)";
    if (options_.secure || !options_.security_dir.empty() || scenario_.security.enabled)
      return "a secure run does not start hosts over ssh yet: start each host by hand with "
             "--host (docs/security.md)";
    for (const HostSpec& host : scenario_.hosts)
      if (host.name != scenario_.clock_host && host.ssh.empty())
        return "host " + host.name +
               " has no ssh destination: one command starts every host but the clock's (" +
               scenario_.clock_host +
               ") over ssh; give it hosts[].ssh, or start every host by hand with --host and "
               "--run-id";
    return "";
  }

  /// The options a part's launcher is given (the rest comes with the scenario).
  std::vector<std::string> part_options(const HostSpec& host) const {
    std::vector<std::string> words = {"--remote", "--host", host.name, "--run-id",
                                      std::to_string(run_id_)};
    if (options_.max_steps != kDefaultMaxSteps)
      words.insert(words.end(), {"--max-steps", std::to_string(options_.max_steps)});
    if (options_.window != 0)
      words.insert(words.end(), {"--window", std::to_string(options_.window)});
    if (options_.timeout.count() > 0)
      words.insert(words.end(), {"--timeout", std::to_string(options_.timeout.count())});
    auto seconds = [](std::chrono::milliseconds ms) {
      std::ostringstream text;
      text << double(ms.count()) / 1000.0;
      return text.str();
    };
    if (options_.discovery_timeout_given)
      words.insert(words.end(), {"--discovery-timeout", seconds(options_.timeouts.discovery)});
    if (options_.stall_timeout_given)
      words.insert(words.end(), {"--stall-timeout", seconds(options_.timeouts.stall)});
    if (options_.dds_trace) words.push_back("--dds-trace");
    if (options_.ignore_check) words.push_back("--ignore-check");
    return words;
  }

  void start_part(const HostSpec& host) {
    Part& part = parts_.emplace_back();
    part.host = &host;
    part.local = host.name == scenario_.clock_host;
    std::vector<std::string> argv;
    if (part.local) {
      argv = {fs::read_symlink("/proc/self/exe").string()};
      for (const std::string& w : part_options(host)) argv.push_back(w);
    } else {
      argv = ssh_argv(options_, host);
      std::string command = shell_word(remote_program(host));
      for (const std::string& w : part_options(host)) command += " " + shell_word(w);
      argv.push_back(command);
    }
    part.child = spawn_piped(argv, true, true, true);
    write_all(part.child.in, scenario_message(scenario_.source_text));
    part.log.open(fs::path(dir_) / ("host-" + host.name + ".log"));
  }

  void send(Part& part, const std::string& line) {
    if (part.child.in >= 0) write_all(part.child.in, line + "\n");
  }

  void fail(const std::string& host, const std::string& reason, bool connection) {
    const auto now = Clock::now();
    if (!failure_) {
      failure_ = Failure{host, reason, connection, now};
      log_line("consensus-launch: host " + host + " failed: " + reason);
      for (Part& p : parts_)
        if (!p.code && !p.stop_sent) {
          send(p, "stop");
          p.stop_sent = true;
        }
      stop_deadline_ = std::min(stop_deadline_, now + kStopLimit);
    } else if (connection && !failure_->connection && now - failure_->at <= kConnectionGrace) {
      log_line("consensus-launch: host " + host + " failed: " + reason +
               " (the true cause of what host " + failure_->host + " reported)");
      failure_ = Failure{host, reason, connection, now};
    }
  }

  void on_line(Part& part, const std::string& line, bool is_err) {
    part.log << line << "\n";
    part.log.flush();
    if (!is_err && line.rfind(kDoneMarker, 0) == 0) {
      part.code = std::atoi(line.c_str() + std::strlen(kDoneMarker));
      // Its launcher wrote its reason to stderr before the marker: read that first.
      drain(part, part.child.err, true);
      start_gathering(part);
      if (part.local) stop_deadline_ = std::min(stop_deadline_, Clock::now() + kStopLimit);
      if (*part.code != 0 && !(part.stop_sent && *part.code == exit_code::kInterrupted))
        fail(host_label(*part.host),
             part.run_failed.empty() ? "its part exited with code " + std::to_string(*part.code)
                                     : part.run_failed,
             false);
      return;
    }
    (is_err ? std::cerr : std::cout) << "[" << part.host->name << "] " << line << std::endl;
    if (is_err) {
      part.err_tail.push_back(line);
      if (part.err_tail.size() > 8) part.err_tail.erase(part.err_tail.begin());
      const std::string marker = "consensus-launch: run failed: ";
      if (line.rfind(marker, 0) == 0) part.run_failed = line.substr(marker.size());
    }
    if (part.local && !is_err && line.find("robots ready after") != std::string::npos &&
        !ready_printed_) {
      ready_printed_ = true;
      std::cout << "launch: robots ready "
                << seconds_text(std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() -
                                                                                      started_))
                << " after the command (" << parts_.size() << " hosts, " << scenario_.robots.size()
                << " robots)" << std::endl;
    }
  }

  void start_gathering(Part& part) {
    part.unpack = fs::path(dir_) / (".part-" + part.host->name);
    fs::create_directories(part.unpack);
    part.tar =
        spawn_piped({"tar", "-x", "-f", "-", "-C", part.unpack.string()}, true, false, false);
    send(part, "send");
  }

  /// Reads what is there; `out` carries lines, then (after the done marker) the tar stream.
  void drain(Part& part, int& fd, bool is_err) {
    char buffer[65536];
    while (fd >= 0) {
      const ssize_t n = ::read(fd, buffer, sizeof buffer);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno == EAGAIN) return;
      if (n <= 0) {
        ::close(fd);
        fd = -1;
        if (!is_err && part.tar.in >= 0) {
          ::close(part.tar.in);
          part.tar.in = -1;
        }
        return;
      }
      std::string& pending = is_err ? part.err_buffer : part.out_buffer;
      if (!is_err && part.code) {  // the tar stream
        write_all(part.tar.in, std::string(buffer, std::size_t(n)));
        continue;
      }
      pending.append(buffer, std::size_t(n));
      std::size_t newline;
      while ((newline = pending.find('\n')) != std::string::npos) {
        std::string line = pending.substr(0, newline);
        pending.erase(0, newline + 1);
        on_line(part, line, is_err);
        if (!is_err && part.code) {  // whatever followed the marker is the tar stream
          if (!pending.empty()) write_all(part.tar.in, pending);
          pending.clear();
          break;
        }
      }
    }
  }

  void on_exit(Part& part) {
    if (part.code) return;  // reported; its end was its own
    const std::string who = host_label(*part.host);
    // ssh's own last word ("Timeout, server ... not responding."), not the part's processes'.
    std::string ssh_said;
    bool launcher_died = false;
    for (const std::string& line : part.err_tail) {
      if (line.rfind("consensus-", 0) != 0) ssh_said = line;
      if (line.find("(the launcher died)") != std::string::npos) launcher_died = true;
    }
    if (launcher_died) {
      fail(who,
           "its consensus-launch died mid-run (its robots report \"the launcher died\"), " +
               describe_status(part.status) + " of " + (part.local ? "the part" : "ssh"),
           true);
      return;
    }
    if (part.local) {
      fail(who,
           "its consensus-launch ended without reporting (" + describe_status(part.status) + ")",
           true);
      return;
    }
    if (WIFEXITED(part.status) && WEXITSTATUS(part.status) == 255) {
      fail(who,
           "the ssh connection ended before its part reported" +
               (ssh_said.empty() ? std::string(" (ssh exited 255: the connection was lost or its "
                                               "consensus-launch was killed)")
                                 : ": " + ssh_said),
           true);
      return;
    }
    fail(who,
         "its consensus-launch ended without reporting (" +
             (WIFEXITED(part.status) && WEXITSTATUS(part.status) > 128
                  ? "killed by signal " + std::to_string(WEXITSTATUS(part.status) - 128)
                  : describe_status(part.status)) +
             ")",
         true);
  }

  void watch() {
    auto all_finished = [&] {
      return std::all_of(parts_.begin(), parts_.end(), [](const Part& p) { return p.finished(); });
    };
    bool cut_off = false;
    auto next_alive = Clock::now();
    while (!all_finished()) {
      if (Clock::now() >= next_alive) {
        for (Part& p : parts_)
          if (!p.exited) send(p, "alive");
        next_alive = Clock::now() + kAlivePeriod;
      }
      std::vector<pollfd> fds;
      for (const Part& p : parts_)
        for (int fd : {p.child.out, p.child.err})
          if (fd >= 0) fds.push_back(pollfd{fd, POLLIN, 0});
      ::poll(fds.data(), fds.size(), 50);
      for (Part& p : parts_) {
        drain(p, p.child.out, false);
        drain(p, p.child.err, true);
        if (!p.exited && waitpid(p.child.pid, &p.status, WNOHANG) == p.child.pid) {
          p.exited = true;
          if (p.child.in >= 0) {
            ::close(p.child.in);
            p.child.in = -1;
          }
          // What it wrote last (ssh's own reason) is in the pipes now: read it first.
          drain(p, p.child.out, false);
          drain(p, p.child.err, true);
          on_exit(p);
        }
        if (p.tar.pid >= 0 && !p.tar_exited &&
            waitpid(p.tar.pid, &p.tar_status, WNOHANG) == p.tar.pid)
          p.tar_exited = true;
      }
      if (stop_requested.load() && !failure_) fail("(this launcher)", "interrupted", false);
      if (!cut_off && Clock::now() > stop_deadline_) {
        // A part that does not report after "stop", or after the clock's host ended (it stops
        // answering though its connection lives, e.g. a stopped launcher): cut its connection;
        // the far side then ends everything it started by itself. A part sending its files
        // goes on (its connection's keepalive bounds that).
        cut_off = true;
        for (Part& p : parts_)
          if (!p.exited && !p.code) {
            fail(host_label(*p.host),
                 "it stopped answering: no end report " + seconds_text(kStopLimit) + " after " +
                     (failure_ ? "the stop" : "the clock's host ended") +
                     "; its connection is closed",
                 false);
            kill(p.child.pid, SIGTERM);
          }
      }
    }
  }

  int finish(RunFolder& folder, const std::string& out) {
    merge_parts(dir_, parts_, scenario_.clock_host);
    for (Part& p : parts_)
      if (p.tar.pid >= 0 && !(WIFEXITED(p.tar_status) && WEXITSTATUS(p.tar_status) == 0)) {
        log_line("consensus-launch: host " + host_label(*p.host) +
                 ": its files did not arrive complete (tar " + describe_status(p.tar_status) + ")");
        if (!failure_)
          failure_ = Failure{host_label(*p.host), "its files did not arrive", false, {}};
      }
    std::string failure_text;
    if (failure_)
      failure_text = failure_->reason == "interrupted"
                         ? "interrupted"
                         : "host " + failure_->host + " failed first: " + failure_->reason;
    if (!failure_)
      for (const RobotSpec& r : scenario_.robots) {
        const std::string problem = check_robot_files(dir_, scenario_, r.id);
        if (!problem.empty()) {
          failure_text = "robot " + std::to_string(r.id) + "'s files are incomplete: " + problem;
          break;
        }
      }
    try {
      if (!failure_text.empty()) {
        write_failed_run_summary(dir_, scenario_, failure_text);
        add_hosts_to_summary(dir_, scenario_, parts_, failure_, run_id_);
        folder.commit();
        log_line("consensus-launch: run failed: " + failure_text);
        log_line("consensus-launch: partial run folder (what the surviving hosts wrote): " + out);
        return failure_ && failure_->reason == "interrupted" ? exit_code::kInterrupted
                                                             : exit_code::kFailure;
      }
      const RunSummary summary = summarize_run(dir_, scenario_, "");
      add_hosts_to_summary(dir_, scenario_, parts_, std::nullopt, run_id_);
      folder.commit();
      std::cout << summary.one_line(scenario_) << "\n"
                << "run folder: " << out << " (" << parts_.size() << " hosts gathered)"
                << std::endl;
      return exit_code::kSuccess;
    } catch (const std::exception& e) {
      log_line(std::string("consensus-launch: run failed: ") + e.what() + " (no run folder kept)");
      return exit_code::kFailure;
    }
  }

  const LaunchOptions& options_;
  const Scenario& scenario_;
  const Clock::time_point started_;
  std::uint64_t run_id_ = 0;
  std::string dir_;
  std::vector<Part> parts_;
  std::optional<Failure> failure_;
  Clock::time_point stop_deadline_ = Clock::time_point::max();
  bool ready_printed_ = false;
};

}  // namespace

std::string build_identity() {
  const std::string id = own_build_id();
  return std::string("consensus ") + CONSENSUS_VERSION + " (build-id " +
         (id.empty() ? "none" : id) + ")";
}

bool starts_hosts_over_ssh(const Scenario& scenario) {
  return std::any_of(scenario.hosts.begin(), scenario.hosts.end(),
                     [](const HostSpec& h) { return !h.ssh.empty(); });
}

int run_over_ssh(const LaunchOptions& options, const Scenario& scenario) {
  ignore_broken_pipes();  // a part gone is found by its exit, not by a signal here
  try {
    OverSsh run(options, scenario);
    return run.run();
  } catch (const std::exception& e) {
    log_line(std::string("consensus-launch: ") + e.what());
    return exit_code::kFailure;
  }
}

int run_remote_preflight() {
  for (const std::string& dead : remove_dead_parts())
    std::cout << "removed-dead-part: " << dead << "\n";
  std::string problem;
  const std::optional<std::string> text = read_scenario_from_stdin(problem);
  if (!text) {
    log_line("consensus-launch --remote-preflight: " + problem);
    return exit_code::kBadInput;
  }
  const fs::path folder = temporary_root();
  std::error_code error;
  const fs::space_info space = fs::space(folder, error);
  std::cout << "identity: " << build_identity() << "\n"
            << "scenario-sha256: " << sha256_hex(*text) << "\n"
            << "folder: " << folder.string() << "\n"
            << "free-bytes: " << (error ? 0 : space.available) << std::endl;
  return exit_code::kSuccess;
}

int run_remote_part(LaunchOptions options) {
  ignore_broken_pipes();
  std::string problem;
  const std::optional<std::string> text = read_scenario_from_stdin(problem);
  if (!text) {
    log_line("consensus-launch --remote: " + problem);
    return exit_code::kBadInput;
  }
  // A private folder (0700) for the scenario and the part's run folder; removed at the end.
  std::string pattern = (temporary_root() / "consensus-part-XXXXXX").string();
  if (!::mkdtemp(pattern.data())) {
    log_line("consensus-launch --remote: cannot make a folder in " + temporary_root().string() +
             ": " + std::strerror(errno));
    return exit_code::kFailure;
  }
  const fs::path folder = pattern;
  write_text_file((folder / "owner").string(), std::to_string(::getpid()) + "\n");
  for (const std::string& dead : remove_dead_parts())
    log_line("consensus-launch --remote: removed the folder of a killed part: " + dead);
  options.scenario_file = (folder / "scenario.yaml").string();
  write_text_file(options.scenario_file, *text);
  options.out_dir = (folder / "run").string();

  // The launcher's later lines: "stop" ends the run now, "send" asks for the files, and the
  // end of input means the launcher (or its connection) is gone: end everything.
  static std::atomic<int> request{0};  // 1 = send, 2 = the launcher is gone
  static std::atomic<std::int64_t> last_heard{Clock::now().time_since_epoch().count()};
  std::thread([] {
    while (request != 2) {
      std::this_thread::sleep_for(200ms);
      if (Clock::now() - Clock::time_point(Clock::duration(last_heard.load())) > kLauncherSilence) {
        log_line("consensus-launch --remote: nothing from the launcher for " +
                 seconds_text(kLauncherSilence) +
                 ": it or its connection is gone; ending this part");
        request = 2;
        stop_requested = true;
      }
    }
  }).detach();
  std::thread([] {
    std::string pending;
    char buffer[256];
    while (true) {
      const ssize_t n = ::read(STDIN_FILENO, buffer, sizeof buffer);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        request = 2;
        stop_requested = true;
        return;
      }
      pending.append(buffer, std::size_t(n));
      last_heard = Clock::now().time_since_epoch().count();
      std::size_t newline;
      while ((newline = pending.find('\n')) != std::string::npos) {
        const std::string line = pending.substr(0, newline);
        pending.erase(0, newline + 1);
        if (line == "stop") stop_requested = true;
        if (line == "send" && request == 0) request = 1;
      }
    }
  }).detach();

  const int code = run_launch(options);
  std::cout << kDoneMarker << code << std::endl;
  while (request == 0) std::this_thread::sleep_for(10ms);
  if (request == 1) {
    std::cout.flush();
    try {
      Piped tar =
          spawn_piped({"tar", "-c", "-f", "-", "-C", options.out_dir, "."}, false, false, false);
      // A tar that cannot write (the launcher went silent meanwhile) is ended with the part.
      int status = 0;
      while (waitpid(tar.pid, &status, WNOHANG) == 0) {
        if (request == 2) kill(tar.pid, SIGKILL);
        std::this_thread::sleep_for(10ms);
      }
    } catch (const std::exception& e) {
      log_line(std::string("consensus-launch --remote: ") + e.what());
    }
  }
  std::error_code ignored;  // what cannot be removed stays in the private folder
  fs::remove_all(folder, ignored);
  return code;
}

}  // namespace consensus::launcher
