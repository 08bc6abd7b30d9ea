#pragma once
// The launcher's supervision rules (docs/architecture.md, "The clock protocol"), as plain code
// over a small interface to the process table: the first failure stops everything, the true
// cause is named (a robot's own failure, the clock's account, the wall-time limit), a child
// that ignores SIGTERM is killed and named, and the run's reason maps onto an exit status.
// The real table (posix_spawn, pipes, waitpid) lives in launcher.cpp; tests use a fake one.
#include <chrono>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "consensus/exit_code/exit_code.hpp"

namespace consensus::launcher {

struct PlannedProcess;  // launch_plan.hpp

/// How a child ended: its exit status, or the signal that killed it.
struct ExitStatus {
  bool signaled = false;
  int value = 0;  ///< exit status, or signal number if `signaled`

  static ExitStatus exited(int status) { return {false, status}; }
  static ExitStatus killed_by(int signal) { return {true, signal}; }
  bool success() const { return !signaled && value == 0; }
};

/// One child as the supervision sees it.
struct SupervisedChild {
  std::string name;  ///< "clock", "robot 3" or "consensus-robot 3"
  long pid = -1;     ///< for messages only
  bool running = true;
  ExitStatus status;
};

/// "robot 3 (pid 1234) was killed by signal 9" / "... exited with status 1".
std::string describe_exit(const SupervisedChild& child);

/// The OS side of supervision: the children and their pipes, signals, and a clock.
class ProcessTable {
 public:
  using Clock = std::chrono::steady_clock;
  struct Exit {
    std::size_t child;  ///< index into the supervised children
    ExitStatus status;
  };
  virtual ~ProcessTable() = default;
  /// Starts `process` with `argv` (its planned command line, completed) and its pipes, and
  /// appends it to the supervised children; throws std::runtime_error naming it if it cannot.
  virtual void start(const PlannedProcess& process, const std::vector<std::string>& argv) = 0;
  /// The address ("127.0.0.1:<port>") that the consensus-robot started as child `child`
  /// reported; throws naming it if it exits first or does not report in time.
  virtual std::string reported_address(std::size_t child) = 0;
  /// A child that exited since the last call (reaped), or nothing; never blocks.
  virtual std::optional<Exit> reap() = 0;
  /// Sleeps until a child may have exited, at most `timeout`.
  virtual void wait(std::chrono::milliseconds timeout) = 0;
  /// SIGTERM and SIGCONT (a stopped, frozen process handles SIGTERM only then).
  virtual void terminate(std::size_t child) = 0;
  /// SIGKILL.
  virtual void kill(std::size_t child) = 0;
  virtual Clock::time_point now() = 0;
  /// Ctrl-C (or SIGTERM) reached the launcher.
  virtual bool interrupted() = 0;
  /// Reads what the children wrote to their report pipes so far.
  virtual void read_reports() = 0;
  /// Once per turn of the loop, after read_reports(): feeds the recording.
  virtual void service() = 0;
  /// What the clock wrote to its --report-fd pipe so far ("" if nothing or no clock here).
  virtual std::string clock_report() const = 0;
  /// What child `child` wrote to its own --report-fd pipe ("" if nothing).
  virtual std::string report(std::size_t child) const = 0;
};

struct SupervisionRules {
  /// After a failure the clock tells the survivors first (they then close their files), so
  /// SIGTERM waits this long; an interrupt is forwarded at once.
  std::chrono::milliseconds terminate_delay{3000};
  /// SIGKILL follows SIGTERM after this long: enough to write metrics and leave DDS cleanly.
  std::chrono::milliseconds kill_delay{5000};
  /// How long the loop sleeps for a child's exit before it checks the clock again.
  std::chrono::milliseconds poll{10};
  /// The whole run's wall-time limit (the launcher's: run_time_limit()).
  std::chrono::steady_clock::duration limit = std::chrono::hours(1);
  /// The exit status of a child the clock stopped because something else failed (and of a
  /// consensus-robot whose agent went silent).
  int stopped_by_other = exit_code::kStoppedByOther;
};

struct SupervisionResult {
  std::string failure;              ///< why the run failed, "" if it did not
  std::vector<std::string> killed;  ///< children that needed SIGKILL, described
};

/// Waits until every child in `children` exited (their state is updated); returns why the run
/// failed. The reason is, in this order: an interrupt, the first child that failed by itself
/// (in its own words if it reported any, else with the clock's account), the wall-time limit,
/// the clock's reason (it names a robot that went silent, e.g. a frozen one, which never exits
/// by itself), and only then a child stopped by the clock or by the launcher's SIGTERM.
SupervisionResult supervise(std::vector<SupervisedChild>& children, ProcessTable& table,
                            const SupervisionRules& rules);

/// Stops every child still running and waits for all of them: SIGTERM (and SIGCONT) at once,
/// SIGKILL after rules.kill_delay. Returns the children that needed SIGKILL, described.
std::vector<std::string> stop_all(std::vector<SupervisedChild>& children, ProcessTable& table,
                                  const SupervisionRules& rules);

/// The wall-time limit of a run: `given` (--timeout, 0 = automatic), else start-up and
/// discovery plus a generous rate for `horizon_s` simulated seconds; never over a year.
std::chrono::steady_clock::duration run_time_limit(std::chrono::seconds given, double horizon_s);

/// Starts `processes` in order, each consensus-robot's reported address given to its agent.
/// Nothing may outlive a failed start: if one cannot start, stops every child already started
/// and waits for them (stop_after_failed_start), then throws. `killed` gets the children that
/// needed SIGKILL on the way.
void start_all(const std::vector<PlannedProcess>& processes, std::vector<SupervisedChild>& children,
               ProcessTable& table, const SupervisionRules& rules,
               std::vector<std::string>& killed);

/// Stops (stop_all) what a failed start left running; returns "<why>; stopped the N
/// process(es) already started".
std::string stop_after_failed_start(std::vector<SupervisedChild>& children, ProcessTable& table,
                                    const SupervisionRules& rules, const std::string& why,
                                    std::vector<std::string>& killed);

/// The launcher's exit status for a run that failed with `failure` ("" = success).
int launch_exit_code(const std::string& failure);

}  // namespace consensus::launcher
