#include "consensus/run/process.hpp"

#include <malloc.h>
#include <sched.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

using consensus::scenario::load_scenario_file;
using consensus::scenario::Scenario;

namespace consensus::run {

std::atomic<bool> stop_requested{false};

namespace {
extern "C" void on_stop_signal(int) { stop_requested.store(true); }
}  // namespace

void install_stop_signals() {
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  // A file over the size limit (ulimit -f) is an error of write(2), EFBIG, which the writers
  // report with the file's name; the default action of SIGXFSZ would kill the process silently.
  std::signal(SIGXFSZ, SIG_IGN);
}

bool follow_parent(long parent) {
  if (parent <= 0) return true;
  // SIGTERM (a clean stop) when the launcher dies, even by SIGKILL. It may have died before
  // this line: then this process is already someone else's child.
  prctl(PR_SET_PDEATHSIG, SIGTERM);
  return long(getppid()) == parent;
}

bool use_batch_scheduling() {
  sched_param param{};
  param.sched_priority = 0;
  return sched_setscheduler(0, SCHED_BATCH, &param) == 0;
}

void keep_freed_memory() {
  mallopt(M_TRIM_THRESHOLD, kKeptFreeMemory);
  mallopt(M_MMAP_THRESHOLD, kLargestHeapAllocation);
}

namespace {
// The state letter of /proc/<pid>/stat ('R', 'S', 'Z', ...), or 0 if it cannot be read.
char process_state(long pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(stat, line)) return 0;
  // "pid (comm) S ...": the command may itself hold spaces and parentheses.
  const auto close = line.rfind(')');
  return close != std::string::npos && close + 2 < line.size() ? line[close + 2] : 0;
}
}  // namespace

bool parent_alive(long parent) {
  if (parent <= 0) return true;
  if (long(getppid()) != parent) return false;
  // A launcher killed by SIGKILL dies one thread at a time: when the thread that started this
  // process exits first, the kernel sends the death signal and hands this process to one of the
  // launcher's remaining threads, so getppid() still names the launcher for a moment. Its main
  // thread is a zombie by then: that is a dead launcher too. (An unreadable /proc leaves
  // getppid() as the only witness.)
  const char state = process_state(parent);
  return state != 'Z' && state != 'X';
}

void trace(const std::string& event, std::chrono::steady_clock::time_point at) {
  if (std::getenv("CONSENSUS_TRACE"))
    log_line("trace: " + event + " at " +
             std::to_string(std::chrono::duration<double>(at.time_since_epoch()).count()));
}

std::optional<Scenario> load_scenario_or_log(const std::string& file, const std::string& program,
                                             std::int64_t max_steps) {
  try {
    return load_scenario_file(file, max_steps);
  } catch (const std::exception& e) {
    log_line(program + ": " + e.what());
    return std::nullopt;
  }
}

std::string seconds_text(std::chrono::milliseconds duration) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g s", double(duration.count()) / 1000.0);
  return buffer;
}

void log_line(const std::string& line) {
  const std::string text = line + "\n";
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(STDERR_FILENO, text.data() + done, text.size() - done);
    if (n <= 0) return;
    done += std::size_t(n);
  }
}

std::string run_tag(std::uint64_t run_id) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "consensus-%016llx",
                static_cast<unsigned long long>(run_id));
  return buffer;
}

}  // namespace consensus::run
