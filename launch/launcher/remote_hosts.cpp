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
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <sstream>
#include <thread>

#include "clock_offsets.hpp"
#include "consensus/dds/security.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/run/timeouts.hpp"
#include "consensus/run/window.hpp"
#include "run_recording.hpp"
#include "security_material.hpp"

using consensus::scenario::EdgeSpec;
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
/// A secure run's material for one host follows its scenario on stdin (security_message).
constexpr const char* kSecurityHeader = "consensus-security ";
/// --realtime pre-flight: the launcher's line, and the host's answer "clock-probe T2 T3 W2 W3"
/// with its CLOCK_MONOTONIC (T) and CLOCK_REALTIME (W) at the probe's arrival and at the
/// answer's departure [ns].
constexpr const char* kClockProbe = "clock-probe";
/// Round trips per host; the one with the shortest round trip gives the offset (NTP's rule).
constexpr int kClockProbeRounds = 8;
/// While a part runs: a probe not answered within this long is given up.
constexpr std::int64_t kRunProbeLimitNs = 5'000'000'000;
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

/// Reads from fd 0 into `data` until `want(data)` asks for no more, never past what it asks
/// for (one byte at a time for a header line), so that what the launcher sends later stays for
/// the next reader (the part's reader thread). False and a reason on failure.
template <class Want>
bool read_stdin_until(std::string& data, Clock::time_point deadline, const std::string& what,
                      Want want, std::string& problem) {
  while (true) {
    const std::size_t more = want(data);
    if (more == 0) return true;
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) {
      problem = "no " + what + " on stdin within " + seconds_text(kScenarioReadTimeout);
      return false;
    }
    pollfd p{STDIN_FILENO, POLLIN, 0};
    if (::poll(&p, 1, int(left.count())) <= 0) continue;
    char buffer[65536];
    const ssize_t n = ::read(STDIN_FILENO, buffer, std::min(sizeof buffer, more));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      problem = "stdin closed before the whole " + what + " arrived";
      return false;
    }
    data.append(buffer, std::size_t(n));
  }
}

/// One line from fd 0 (without its newline), at most `limit` bytes.
std::optional<std::string> read_stdin_line(Clock::time_point deadline, std::size_t limit,
                                           const std::string& what, std::string& problem) {
  std::string line;
  bool too_long = false;
  if (!read_stdin_until(
          line, deadline, what,
          [&](const std::string& d) -> std::size_t {
            if (!d.empty() && d.back() == '\n') return 0;
            if (d.size() > limit) {
              too_long = true;
              return 0;
            }
            return 1;
          },
          problem))
    return std::nullopt;
  if (too_long) {
    problem = "a line of more than " + std::to_string(limit) + " bytes where the " + what +
              " was expected on stdin";
    return std::nullopt;
  }
  line.pop_back();
  return line;
}

/// Exactly `size` bytes from fd 0.
std::optional<std::string> read_stdin_bytes(std::size_t size, Clock::time_point deadline,
                                            const std::string& what, std::string& problem) {
  std::string data;
  if (!read_stdin_until(
          data, deadline, what, [&](const std::string& d) { return size - d.size(); }, problem))
    return std::nullopt;
  return data;
}

/// "<header><decimal>" -> the number, if it is one and at most `limit`.
std::optional<std::size_t> header_count(const std::string& line, const std::string& header,
                                        std::size_t limit) {
  if (line.rfind(header, 0) != 0) return std::nullopt;
  const std::string digits = line.substr(header.size());
  if (digits.empty() || digits.size() > 12 ||
      !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return std::nullopt;
  const std::size_t n = std::size_t(std::stoull(digits));
  if (n > limit) return std::nullopt;
  return n;
}

/// Reads "consensus-scenario <bytes>\n<text>" from fd 0; "" and a reason on failure.
std::optional<std::string> read_scenario_from_stdin(std::string& problem) {
  const auto deadline = Clock::now() + kScenarioReadTimeout;
  const std::optional<std::string> header = read_stdin_line(deadline, 64, "scenario", problem);
  if (!header) return std::nullopt;
  const std::optional<std::size_t> size = header_count(*header, kScenarioHeader, kMaxScenarioBytes);
  if (!size) {
    problem = "expected '" + std::string(kScenarioHeader) + "<bytes>' on stdin";
    return std::nullopt;
  }
  return read_stdin_bytes(*size, deadline, "scenario", problem);
}

/// The participants ("clock", "robot_3") a host runs: the ones whose security material it gets.
std::vector<std::string> participants_of(const Scenario& scenario, const std::string& host) {
  std::vector<std::string> names;
  if (host == scenario.clock_host) names.push_back(dds::clock_participant());
  for (const RobotSpec& r : scenario.robots)
    if (r.host == host) names.push_back(dds::robot_participant(r.id));
  return names;
}

/// "consensus-security <files>\n", then per file "<name> <bytes>\n<bytes>": the CA
/// certificate, the governance and, per participant of the host, its certificate, private key
/// and permissions (signed, and the unsigned copy the part's check reads). Never the CA's key:
/// no host but the launcher's can mint identities.
std::string security_message(const std::string& folder,
                             const std::vector<std::string>& participants) {
  std::vector<std::string> files;
  auto add = [&](const std::string& path) {
    const std::string name = fs::path(path).filename().string();
    if (std::find(files.begin(), files.end(), name) == files.end()) files.push_back(name);
  };
  for (const std::string& p : participants) {
    const dds::SecurityFiles f = dds::security_files(folder, p);
    for (const std::string* file : {&f.ca_certificate, &f.governance, &f.identity_certificate,
                                    &f.private_key, &f.permissions})
      add(*file);
    const fs::path unsigned_permissions = fs::path(folder) / (p + ".permissions.xml");
    if (fs::is_regular_file(unsigned_permissions)) add(unsigned_permissions.string());
  }
  std::string message = kSecurityHeader + std::to_string(files.size()) + "\n";
  for (const std::string& name : files) {
    std::ifstream in(fs::path(folder) / name, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    if (!in) throw std::runtime_error("cannot read " + (fs::path(folder) / name).string());
    message += name + " " + std::to_string(text.str().size()) + "\n" + text.str();
  }
  return message;
}

bool plain_file_name(const std::string& name) {
  return !name.empty() && name.size() <= 64 && name[0] != '.' &&
         std::all_of(name.begin(), name.end(), [](char c) {
           return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
         });
}

/// Reads a security_message from fd 0 into the new folder `folder` (0700, files 0600 whatever
/// the umask, created exclusively, no symlink followed); false and a reason on failure.
bool receive_security_material(const fs::path& folder, std::string& problem) {
  const auto deadline = Clock::now() + kScenarioReadTimeout;
  const std::string what = "security material";
  const std::optional<std::string> header = read_stdin_line(deadline, 64, what, problem);
  if (!header) return false;
  const std::optional<std::size_t> count = header_count(*header, kSecurityHeader, 256);
  if (!count) {
    problem = "expected '" + std::string(kSecurityHeader) + "<files>' on stdin";
    return false;
  }
  if (::mkdir(folder.c_str(), 0700) != 0 || ::chmod(folder.c_str(), 0700) != 0) {
    problem = "cannot make " + folder.string() + ": " + std::strerror(errno);
    return false;
  }
  for (std::size_t i = 0; i < *count; ++i) {
    const std::optional<std::string> line = read_stdin_line(deadline, 128, what, problem);
    if (!line) return false;
    const std::size_t blank = line->find(' ');
    const std::string name = line->substr(0, blank);
    const std::optional<std::size_t> size = blank == std::string::npos
                                                ? std::nullopt
                                                : header_count(line->substr(blank), " ", 1u << 20);
    if (!plain_file_name(name) || !size) {
      problem = "expected '<file name> <bytes>' of security file " + std::to_string(i + 1) +
                ", got '" + line->substr(0, 80) + "'";
      return false;
    }
    const std::optional<std::string> data = read_stdin_bytes(*size, deadline, what, problem);
    if (!data) return false;
    const fs::path path = folder / name;
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
    if (fd < 0 || ::fchmod(fd, 0600) != 0) {
      problem = "cannot create " + path.string() + ": " + std::strerror(errno);
      if (fd >= 0) ::close(fd);
      return false;
    }
    std::size_t done = 0;
    while (done < data->size()) {
      const ssize_t n = ::write(fd, data->data() + done, data->size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      done += std::size_t(n);
    }
    if (::close(fd) != 0 || done != data->size()) {
      problem = "cannot write " + path.string() + ": " + std::strerror(errno);
      return false;
    }
  }
  return true;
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
  // --realtime, a host reached by ssh: clock probes over its connection while it runs (the
  // offset's drift, docs/hardware.md "Several hosts").
  ClockProbe probe;                 ///< the one in flight: t1 > 0
  long long probe_id = 0;           ///< its number
  std::vector<ClockOffset> recent;  ///< the last kClockProbeRounds answers, one round each
  int run_probes = 0;               ///< answers during the run
  std::int64_t read_at = 0, read_at_wall = 0;  ///< when its stdout was last read
  /// The offset now: the shortest round trip of the recent answers (the pre-flight's rule).
  std::optional<ClockOffset> current_offset() const {
    if (recent.empty()) return std::nullopt;
    return *std::min_element(recent.begin(), recent.end(), [](const auto& a, const auto& b) {
      return a.round_trip_s < b.round_trip_s;
    });
  }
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

/// CLOCK_REALTIME in nanoseconds (what NTP and PTP discipline), for the pre-flight's report.
std::int64_t wall_clock_ns() {
  timespec now{};
  clock_gettime(CLOCK_REALTIME, &now);
  return std::int64_t(now.tv_sec) * 1000000000 + now.tv_nsec;
}

/// A host's answer to a probe that arrived at `arrived` (CLOCK_MONOTONIC) and `arrived_wall`
/// (CLOCK_REALTIME): "clock-probe [ID] T2 T3 W2 W3" (a running part's probes carry the id the
/// launcher gave them), the departure stamped last, in one write() (a pipe keeps a write of up
/// to PIPE_BUF bytes whole among the part's other output lines).
void answer_clock_probe(std::int64_t arrived, std::int64_t arrived_wall,
                        const std::string& id = "") {
  char answer[160];
  const std::int64_t departs_wall = wall_clock_ns();
  const std::int64_t departs = realtime::monotonic_ns();
  const int size = std::snprintf(
      answer, sizeof answer, "%s%s%s %lld %lld %lld %lld\n", kClockProbe, id.empty() ? "" : " ",
      id.c_str(), static_cast<long long>(arrived), static_cast<long long>(departs),
      static_cast<long long>(arrived_wall), static_cast<long long>(departs_wall));
  write_all(STDOUT_FILENO, std::string(answer, std::size_t(size)));
}

/// Reads a probe's answer line into `probe` (t2, t3, w2, w3), stamped as arrived at `t4` and
/// `w4`; false if the line is not one, or (`id` > 0) not the answer to probe `id`.
bool read_probe_answer(const std::string& line, std::int64_t t4, std::int64_t w4, ClockProbe& probe,
                       long long id = 0) {
  long long t2 = 0, t3 = 0, w2 = 0, w3 = 0, answered = 0;
  char extra = 0;
  if (id > 0 ? std::sscanf(line.c_str(), "clock-probe %lld %lld %lld %lld %lld%c", &answered, &t2,
                           &t3, &w2, &w3, &extra) != 5 ||
                   answered != id
             : std::sscanf(line.c_str(), "clock-probe %lld %lld %lld %lld%c", &t2, &t3, &w2, &w3,
                           &extra) != 4)
    return false;
  probe.t2 = t2;
  probe.t3 = t3;
  probe.w2 = w2;
  probe.w3 = w3;
  probe.t4 = t4;
  probe.w4 = w4;
  return true;
}

struct PreflightResult {
  std::vector<std::string> refusals;
  std::map<std::string, ClockOffset> clock_offsets;  ///< by host name; --realtime only
};

/// Checks every ssh host at once: reachable, same build, scenario intact, room on disk and,
/// for --realtime, its clock offset.
PreflightResult preflight(const LaunchOptions& options, const Scenario& scenario,
                          const std::vector<const HostSpec*>& hosts) {
  const std::string here = build_identity();
  const std::string hash = sha256_hex(scenario.source_text);
  struct Probe {
    const HostSpec* host = nullptr;
    Piped child;
    std::string out, err;
    bool exited = false;
    int status = 0;
    std::size_t scanned = 0;  ///< how much of `out` was read as lines
    ClockProbe probe;         ///< the one in flight: t1 > 0
    ClockOffset clock;
  };
  std::vector<Probe> probes;
  for (const HostSpec* host : hosts) {
    std::vector<std::string> argv = ssh_argv(options, *host);
    argv.push_back(shell_word(remote_program(*host)) + " --remote-preflight");
    Probe& probe = probes.emplace_back();
    probe.host = host;
    probe.child = spawn_piped(argv, true, true, true);
    write_all(probes.back().child.in, scenario_message(scenario.source_text));
    if (!options.realtime) {  // else open for the clock probes
      ::close(probes.back().child.in);
      probes.back().child.in = -1;
    }
  }
  auto send_probe = [](Probe& p) {
    if (p.child.in < 0) return;
    const std::string line = std::string(kClockProbe) + "\n";
    p.probe.w1 = wall_clock_ns();
    p.probe.t1 = realtime::monotonic_ns();
    write_all(p.child.in, line);
  };
  auto close_input = [](Probe& p) {
    if (p.child.in >= 0) ::close(p.child.in);
    p.child.in = -1;
  };
  // Lines as they arrive: the end of the report starts the clock probes, each answer the next.
  auto scan = [&](Probe& p, std::int64_t arrived, std::int64_t arrived_wall) {
    std::size_t newline;
    while ((newline = p.out.find('\n', p.scanned)) != std::string::npos) {
      const std::string line = p.out.substr(p.scanned, newline - p.scanned);
      p.scanned = newline + 1;
      if (!options.realtime) continue;
      if (line.rfind("free-bytes: ", 0) == 0) {
        send_probe(p);
        continue;
      }
      if (p.probe.t1 <= 0 || !read_probe_answer(line, arrived, arrived_wall, p.probe)) continue;
      p.clock.add(p.probe);
      p.probe.t1 = 0;
      if (p.clock.rounds < kClockProbeRounds)
        send_probe(p);
      else
        close_input(p);
    }
  };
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
        const std::int64_t arrived = realtime::monotonic_ns();  // t4 of a probe's answer
        const std::int64_t arrived_wall = wall_clock_ns();
        if (n > 0) {
          (fd == &p.child.out ? p.out : p.err).append(buffer, std::size_t(n));
          if (fd == &p.child.out) scan(p, arrived, arrived_wall);
        } else if (n == 0 || (errno != EAGAIN && errno != EINTR)) {
          ::close(*fd);
          *fd = -1;
        }
      }
      if (!p.exited && waitpid(p.child.pid, &p.status, WNOHANG) == p.child.pid) p.exited = true;
    }
  }
  PreflightResult result;
  std::vector<std::string>& refusals = result.refusals;
  const std::int64_t total_robots = std::int64_t(scenario.robots.size());
  for (Probe& p : probes) {
    const std::string who = "host " + host_label(*p.host) + ": ";
    close_input(p);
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
      continue;
    }
    if (options.realtime && p.clock.rounds < kClockProbeRounds) {
      refusals.push_back(
          who + "its clock offset could not be measured: " + std::to_string(p.clock.rounds) +
          " of " + std::to_string(kClockProbeRounds) + " probes answered");
      continue;
    }
    if (options.realtime) result.clock_offsets[p.host->name] = p.clock;
  }
  return result;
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
                          std::uint64_t run_id, const std::map<std::string, ClockOffset>& offsets,
                          const std::vector<std::string>& offset_warnings) {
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
    if (const auto found = offsets.find(host.name); found != offsets.end()) {
      const ClockOffset& c = found->second;
      nlohmann::ordered_json clock;
      // The POSIX clock compared. Not "time_base": robot_<id>.json's realtime.time_base is an
      // object, the clock a robot's figures are on (docs/hardware.md, "The figures").
      clock["clock_id"] = "CLOCK_MONOTONIC";
      clock["against"] = scenario.clock_host;
      clock["offset_s"] = c.offset_s;
      clock["uncertainty_s"] = c.uncertainty_s;
      if (host.name != scenario.clock_host) {
        clock["round_trip_s"] = c.round_trip_s;
        clock["rounds"] = c.rounds;
        clock["realtime_offset_s"] = c.wall_offset_s;  // CLOCK_REALTIME, for information
        for (const Part& part : parts)
          if (part.host == &host) {
            nlohmann::ordered_json drift;
            drift["probes"] = part.run_probes;
            if (const std::optional<ClockOffset> end = part.current_offset()) {
              const ClockDrift d = drift_between(c, *end);
              drift["end_offset_s"] = end->offset_s;
              drift["end_uncertainty_s"] = end->uncertainty_s;
              drift["change_s"] = d.change_s;
              drift["change_uncertainty_s"] = d.uncertainty_s;
              drift["interval_s"] = d.interval_s;
              drift["ppm"] = d.ppm();
              drift["ppm_uncertainty"] = d.ppm_uncertainty();
            }
            clock["drift"] = drift;
          }
      }
      h["clock_offset"] = clock;
    }
    hosts.push_back(h);
  }
  if (!offsets.empty()) summary["clock_offset_warnings"] = offset_warnings;
  summary["run_id"] = run_tag(run_id);
  summary["hosts"] = hosts;
  if (failure) summary["failed_host"] = failure->host;
  write_text_file((dir / "summary.json.tmp").string(), summary.dump(2) + "\n");
  fs::rename(dir / "summary.json.tmp", file);
}

class OverSsh {
 public:
  OverSsh(const LaunchOptions& options, const Scenario& scenario)
      : options_(options),
        scenario_(scenario),
        started_(Clock::now()),
        secure_(options.secure || !options.security_dir.empty() || scenario.security.enabled) {}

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
    prepare_security();
    const auto t0 = Clock::now();
    const PreflightResult checked = preflight(options_, scenario_, remote);
    for (const std::string& r : checked.refusals) log_line("consensus-launch: pre-flight: " + r);
    if (!checked.refusals.empty()) {
      log_line("consensus-launch: nothing was started (" + std::to_string(checked.refusals.size()) +
               " of " + std::to_string(remote.size()) + " host(s) refused)");
      return exit_code::kFailure;
    }
    std::cout << "launch: pre-flight of " << remote.size() << " ssh host(s) passed in "
              << seconds_text(
                     std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0))
              << " (" << build_identity() << ")" << std::endl;
    if (options_.realtime && !admit_clock_offsets(checked.clock_offsets))
      return exit_code::kFailure;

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
  /// Prints every host's measured clock offset and judges what is left of it once every
  /// process converts its times by it, the uncertainty (judge_clock_offsets): false (nothing
  /// started) if real time is refused.
  bool admit_clock_offsets(const std::map<std::string, ClockOffset>& measured) {
    clock_offsets_ = measured;
    clock_offsets_[scenario_.clock_host] = ClockOffset{};  // the reference
    for (const auto& [name, c] : measured)
      std::cout << "launch: clock offset of host " << name << " against " << scenario_.clock_host
                << ": " << (c.offset_s >= 0 ? "+" : "-") << milliseconds_text(std::abs(c.offset_s))
                << " ± " << milliseconds_text(c.uncertainty_s)
                << " (CLOCK_MONOTONIC, the shortest of " << c.rounds
                << " round trips over ssh: " << milliseconds_text(c.round_trip_s)
                << "; CLOCK_REALTIME, which chrony or PTP keep together: "
                << (c.wall_offset_s >= 0 ? "+" : "-")
                << milliseconds_text(std::abs(c.wall_offset_s)) << ")" << std::endl;
    const OffsetVerdict verdict = judge_clock_offsets(scenario_, clock_offsets_);
    offset_warnings_ = verdict.warnings;
    for (const std::string& w : verdict.warnings)
      log_line("consensus-launch: warning: real time: " + w);
    for (const std::string& r : verdict.refusals)
      log_line("consensus-launch: pre-flight: real time refused: " + r);
    if (verdict.refusals.empty()) return true;
    log_line(
        "consensus-launch: nothing was started (the hosts' clock offsets are not known well "
        "enough for this scenario's delays)");
    return false;
  }

  /// A secure run's material, on this host only: a lab's folder (checked for every participant
  /// of every host) or a new CA for this run. Each part gets its own participants' share over
  /// its ssh connection (security_message); the CA key never leaves this host.
  void prepare_security() {
    if (!secure_) return;
    const std::string given =
        !options_.security_dir.empty() ? options_.security_dir : scenario_.security.dir;
    if (given.empty()) {
      std::vector<std::string> orphans;
      run_security_.emplace(scenario_, orphans);
      for (const std::string& orphan : orphans)
        log_line("consensus-launch: removed the security material of a killed launch: " + orphan);
      security_dir_ = run_security_->path();
      return;
    }
    security_dir_ = fs::absolute(given).string();
    std::vector<std::string> everyone;
    for (const HostSpec& host : scenario_.hosts)
      for (const std::string& p : participants_of(scenario_, host.name)) everyone.push_back(p);
    const std::string problem = security::check_security_folder(scenario_, security_dir_, everyone);
    if (!problem.empty()) throw std::runtime_error("secure run refused: " + problem);
  }

  std::string refusal_of_scenario() const {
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
    if (secure_) words.push_back("--security-stdin");  // the material follows the scenario
    if (options_.realtime) words.push_back("--realtime");
    if (const auto c = clock_offsets_.find(host.name);
        options_.realtime && c != clock_offsets_.end() && host.name != scenario_.clock_host)
      words.insert(words.end(),
                   {"--clock-offset-ns", std::to_string(c->second.offset_ns()),
                    "--clock-uncertainty-ns", std::to_string(c->second.uncertainty_ns())});
    if (options_.per_robot) words.push_back("--per-robot");
    if (options_.pin_cpus) words.push_back("--pin-cpus");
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
    if (secure_)
      write_all(part.child.in,
                security_message(security_dir_, participants_of(scenario_, host.name)));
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
    if (!is_err && line.rfind(std::string(kClockProbe) + " ", 0) == 0) {
      // An answer to the probe in flight, or a late one to a probe given up (dropped).
      if (part.probe.t1 > 0 &&
          read_probe_answer(line, part.read_at, part.read_at_wall, part.probe, part.probe_id))
        on_clock_probe(part);
      return;
    }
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

  /// --realtime: a clock probe to every host reached by ssh that is running (not yet
  /// reported), once a second with the launcher's "alive", one at a time, numbered: one not
  /// answered within kRunProbeLimit is given up (its answer, if it comes, is dropped). Once a
  /// second: the offset's change over a run is what is measured, and chrony keeps it small,
  /// so more would only load the hosts' connections.
  void probe_clocks() {
    if (!options_.realtime) return;
    const std::int64_t now = realtime::monotonic_ns();
    for (Part& p : parts_) {
      if (p.local || p.exited || p.code || p.child.in < 0) continue;
      if (p.probe.t1 > 0 && now - p.probe.t1 < kRunProbeLimitNs) continue;
      p.probe = ClockProbe{};
      p.probe.w1 = wall_clock_ns();
      p.probe.t1 = realtime::monotonic_ns();
      send(p, std::string(kClockProbe) + " " + std::to_string(++p.probe_id));
    }
  }

  /// The offset each host's processes convert by is the pre-flight's; the true one drifts.
  /// Once a host has a full window of answers (as many as the pre-flight took), the error of
  /// that conversion now, |offset now - offset at the start| + the uncertainty now, is judged
  /// by the pre-flight's edge rule (judge_clock_errors): half an edge's delay or more is
  /// warned about once; the whole delay fails the run, since from then on every sample on
  /// that edge may be late by the clocks alone.
  void on_clock_probe(Part& part) {
    ClockOffset one;
    one.add(part.probe);
    part.probe = ClockProbe{};
    ++part.run_probes;
    part.recent.push_back(one);
    if (part.recent.size() > std::size_t(kClockProbeRounds)) part.recent.erase(part.recent.begin());
    if (part.recent.size() < std::size_t(kClockProbeRounds) || failure_) return;
    const OffsetVerdict verdict = judge_drift();
    for (const std::string& r : verdict.refusals) {
      // The host the rule names first (an edge names both of its hosts).
      const Part* named = &part;
      std::size_t first = std::string::npos;
      for (const Part& p : parts_)
        if (const std::size_t at = r.find("host " + p.host->name + "'s clock offset"); at < first) {
          first = at;
          named = &p;
        }
      fail(host_label(*named->host),
           "real time: its clock's conversion is no longer good enough (drift or a slower "
           "connection): " +
               r,
           false);
      return;
    }
    if (!verdict.warnings.empty() && !drift_warned_) {
      drift_warned_ = true;  // once: the end's figures follow (report_drift)
      for (const std::string& w : verdict.warnings) {
        log_line("consensus-launch: warning: real time, while running: " + w);
        offset_warnings_.push_back("drift: " + w);
      }
    }
  }

  /// The edge rule over every host's conversion error now (ClockDrift::error_s), for the hosts
  /// with a full window of answers (fewer give no fair shortest round trip).
  OffsetVerdict judge_drift() const {
    std::map<std::string, double> error;
    std::map<std::string, std::string> described;
    for (const Part& p : parts_) {
      const auto start = clock_offsets_.find(p.host->name);
      const std::optional<ClockOffset> now = p.current_offset();
      if (p.local || start == clock_offsets_.end() || !now ||
          p.recent.size() < std::size_t(kClockProbeRounds))
        continue;
      const ClockDrift d = drift_between(start->second, *now);
      error[p.host->name] = d.error_s(*now);
      described[p.host->name] =
          "host " + p.host->name + "'s clock offset moved by " + (d.change_s >= 0 ? "+" : "-") +
          milliseconds_text(std::abs(d.change_s)) + " in " +
          seconds_text(std::chrono::milliseconds(std::llround(d.interval_s * 1e3))) +
          " (known to ± " + milliseconds_text(now->uncertainty_s) + " now)";
    }
    return judge_clock_errors(scenario_, error, described, true);
  }

  /// At the end: each host's drift over the run (live output; summary.json has it too), and
  /// what the edge rule says of it (judge_drift: hosts with a full window), as warnings: the
  /// run is over, and its late-sample counts say what the clocks did to it.
  void report_drift() {
    if (!options_.realtime) return;
    for (const Part& p : parts_) {
      const auto start = clock_offsets_.find(p.host->name);
      if (p.local || start == clock_offsets_.end()) continue;
      const std::optional<ClockOffset> end = p.current_offset();
      if (!end) {
        std::cout << "launch: clock drift of host " << p.host->name
                  << ": not measured (no clock probe answered during the run)" << std::endl;
        continue;
      }
      const ClockDrift d = drift_between(start->second, *end);
      char ppm[64];
      std::snprintf(ppm, sizeof ppm, "%+.1f ppm ± %.1f ppm", d.ppm(), d.ppm_uncertainty());
      std::cout << "launch: clock drift of host " << p.host->name << " against "
                << scenario_.clock_host << " over the run: " << (d.change_s >= 0 ? "+" : "-")
                << milliseconds_text(std::abs(d.change_s)) << " ± "
                << milliseconds_text(d.uncertainty_s) << " in "
                << seconds_text(std::chrono::milliseconds(std::llround(d.interval_s * 1e3))) << " ("
                << ppm << "; " << p.run_probes << " probes over its connection)" << std::endl;
    }
    const OffsetVerdict verdict = judge_drift();
    for (const auto* list : {&verdict.refusals, &verdict.warnings})
      for (const std::string& w : *list) {
        const std::string text = "drift: " + w;
        if (std::find(offset_warnings_.begin(), offset_warnings_.end(), text) !=
            offset_warnings_.end())
          continue;
        log_line("consensus-launch: warning: real time, at the end of the run: " + w);
        offset_warnings_.push_back(text);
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
      if (!is_err && n > 0) {  // t4 of a clock probe's answer in it
        part.read_at = realtime::monotonic_ns();
        part.read_at_wall = wall_clock_ns();
      }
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
        probe_clocks();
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
    report_drift();
    merge_parts(dir_, parts_, scenario_.clock_host);
    // The clock host recorded the robots it saw; with every host's files here, run.mcap gets
    // all of them (docs/recording.md, "Who writes it, and why").
    std::string recording_error;
    try {
      LaunchRecording::rebuild(scenario_, dir_);
    } catch (const std::exception& e) {
      recording_error = e.what();
      log_line("consensus-launch: run.mcap could not be rebuilt from the gathered files: " +
               recording_error);
    }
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
    if (failure_text.empty() && !recording_error.empty())
      failure_text = "run.mcap could not be rebuilt from the gathered files: " + recording_error;
    try {
      if (!failure_text.empty()) {
        write_failed_run_summary(dir_, scenario_, failure_text);
        add_hosts_to_summary(dir_, scenario_, parts_, failure_, run_id_, clock_offsets_,
                             offset_warnings_);
        folder.commit();
        log_line("consensus-launch: run failed: " + failure_text);
        log_line("consensus-launch: partial run folder (what the surviving hosts wrote): " + out);
        return failure_ && failure_->reason == "interrupted" ? exit_code::kInterrupted
                                                             : exit_code::kFailure;
      }
      const RunSummary summary = summarize_run(dir_, scenario_, "");
      add_hosts_to_summary(dir_, scenario_, parts_, std::nullopt, run_id_, clock_offsets_,
                           offset_warnings_);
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
  const bool secure_;
  std::string security_dir_;  ///< a secure run's material on this host
  std::optional<security::RunSecurityFolder> run_security_;  ///< a new CA for this run only
  std::map<std::string, ClockOffset> clock_offsets_;         ///< --realtime, by host name
  std::vector<std::string> offset_warnings_;
  bool drift_warned_ = false;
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
  // --realtime: the launcher's clock probes, each answered with this host's CLOCK_MONOTONIC at
  // its arrival and at the answer's departure (the ClockOffset rule), until stdin ends.
  while (true) {
    std::string problem;
    const std::optional<std::string> line =
        read_stdin_line(Clock::now() + kScenarioReadTimeout, 64, "clock probe", problem);
    if (!line || *line != kClockProbe) break;
    const std::int64_t arrived = realtime::monotonic_ns();
    answer_clock_probe(arrived, wall_clock_ns());
  }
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
  if (options.security_on_stdin) {
    // This host's participants' keys, in the part's private folder (removed with it).
    const fs::path material = folder / "security";
    if (!receive_security_material(material, problem)) {
      log_line("consensus-launch --remote: " + problem);
      std::error_code ignored;
      fs::remove_all(folder, ignored);
      return exit_code::kBadInput;
    }
    options.security_dir = material.string();
  }
  // The launcher starts parts only after its pre-flight measured and bounded every host's
  // clock offset, which is what real time over several hosts needs.
  options.clock_offsets_bounded = true;

  // The launcher's later lines: "stop" ends the run now, "send" asks for the files, and the
  // end of input means the launcher (or its connection) is gone: end everything.
  static std::atomic<int> request{0};  // 1 = send, 2 = the launcher is gone
  // Clock probes are answered on stdout until the done marker: after it, stdout is the tar
  // stream of the run folder.
  static std::mutex stdout_lines;
  static bool probes_answered = true;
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
        const std::string probe = std::string(kClockProbe) + " ";
        if (line.rfind(probe, 0) == 0 && line.size() <= probe.size() + 20 &&
            line.find_first_not_of("0123456789", probe.size()) == std::string::npos) {
          const std::int64_t arrived = realtime::monotonic_ns();
          const std::int64_t arrived_wall = wall_clock_ns();
          std::lock_guard<std::mutex> lock(stdout_lines);
          if (probes_answered) answer_clock_probe(arrived, arrived_wall, line.substr(probe.size()));
        }
        if (line == "stop") stop_requested = true;
        if (line == "send" && request == 0) request = 1;
      }
    }
  }).detach();

  const int code = run_launch(options);
  {
    std::lock_guard<std::mutex> lock(stdout_lines);
    probes_answered = false;
    std::cout << kDoneMarker << code << std::endl;
  }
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
