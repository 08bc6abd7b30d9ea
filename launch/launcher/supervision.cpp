// The launcher's supervision rules over an abstract process table (docs/architecture.md,
// "The clock protocol").
#include "supervision.hpp"

#include <algorithm>
#include <map>
#include <stdexcept>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/run/process.hpp"
#include "launch_plan.hpp"

namespace consensus::launcher {

std::string describe_exit(const SupervisedChild& child) {
  if (child.status.signaled)
    return child.name + " (pid " + std::to_string(child.pid) + ") was killed by signal " +
           std::to_string(child.status.value);
  return child.name + " (pid " + std::to_string(child.pid) + ") exited with status " +
         std::to_string(child.status.value);
}

namespace {

using Clock = ProcessTable::Clock;

bool any_running(const std::vector<SupervisedChild>& children) {
  return std::any_of(children.begin(), children.end(),
                     [](const SupervisedChild& c) { return c.running; });
}

std::string first_line(const std::string& text) { return text.substr(0, text.find('\n')); }

/// "robot 2 (pid 1234) did not stop within 5 s of SIGTERM: killed".
std::string killed_text(const SupervisedChild& child, std::chrono::milliseconds kill_delay) {
  return child.name + " (pid " + std::to_string(child.pid) + ") did not stop within " +
         run::seconds_text(kill_delay) + " of SIGTERM: killed";
}

}  // namespace

SupervisionResult supervise(std::vector<SupervisedChild>& children, ProcessTable& table,
                            const SupervisionRules& rules) {
  const auto started = table.now();
  SupervisionResult result;
  std::string failure, consequence;
  std::optional<std::size_t> cause;  ///< the first child that failed by itself
  std::optional<Clock::time_point> terminate_at, kill_at;
  bool terminating = false;  ///< SIGTERM sent to what was left
  std::vector<bool> killed(children.size(), false);
  while (any_running(children)) {
    table.read_reports();
    table.service();
    if (const std::optional<ProcessTable::Exit> exit = table.reap()) {
      SupervisedChild& child = children.at(exit->child);
      child.running = false;
      child.status = exit->status;
      run::trace(child.name + " exited");
      if (child.status.success()) continue;
      // An exit with "stopped by another" is a consequence: the clock stopped it because
      // something else failed (so is a consensus-robot's watchdog exit: its agent went
      // silent). After the launcher's own SIGTERM an exit says nothing about the cause either.
      if ((!child.status.signaled && child.status.value == rules.stopped_by_other) || terminating) {
        if (consequence.empty()) consequence = describe_exit(child);
      } else if (failure.empty()) {
        failure = describe_exit(child);
        cause = exit->child;
      }
      continue;
    }
    const auto now = table.now();
    if (failure.empty() && table.interrupted()) failure = "interrupted";
    if (failure.empty() && now - started > rules.limit)
      failure =
          "the run exceeded its wall-time limit of " +
          run::seconds_text(std::chrono::duration_cast<std::chrono::milliseconds>(rules.limit));
    if ((!failure.empty() || !consequence.empty()) && !terminate_at) {
      terminate_at = now + (failure == "interrupted" ? Clock::duration(0)
                                                     : Clock::duration(rules.terminate_delay));
      kill_at = *terminate_at + rules.kill_delay;
    }
    if (terminate_at && now >= *terminate_at) {
      for (std::size_t i = 0; i < children.size(); ++i)
        if (children[i].running) table.terminate(i);
      terminate_at = Clock::time_point::max();
      terminating = true;
    }
    if (kill_at && now >= *kill_at)
      for (std::size_t i = 0; i < children.size(); ++i)
        if (children[i].running && !killed[i]) {
          table.kill(i);
          killed[i] = true;
          result.killed.push_back(killed_text(children[i], rules.kill_delay));
        }
    table.wait(rules.poll);
  }
  table.read_reports();
  if (failure == "interrupted") {
    result.failure = failure;
    return result;
  }
  // A child that failed by itself and said why (its link never came up, say): its words, not
  // the clock's account of the exit.
  if (cause && !table.report(*cause).empty()) {
    result.failure = failure + ": " + first_line(table.report(*cause));
    return result;
  }
  const std::string clock_said = first_line(table.clock_report());
  if (cause && !clock_said.empty()) {
    if (children[*cause].name == "clock") {
      result.failure = "the clock stopped the run: " + clock_said;
      return result;
    }
    if (!children[*cause].status.signaled) {
      result.failure = failure + ": " + clock_said;
      return result;
    }
  }
  if (!failure.empty())
    result.failure = failure;
  else if (!clock_said.empty())
    result.failure = "the clock stopped the run: " + clock_said;
  else
    result.failure = consequence;
  return result;
}

std::vector<std::string> stop_all(std::vector<SupervisedChild>& children, ProcessTable& table,
                                  const SupervisionRules& rules) {
  std::vector<std::string> killed;
  for (std::size_t i = 0; i < children.size(); ++i)
    if (children[i].running) table.terminate(i);
  const auto kill_at = table.now() + rules.kill_delay;
  bool kill_sent = false;
  while (true) {
    while (const std::optional<ProcessTable::Exit> exit = table.reap()) {
      children.at(exit->child).running = false;
      children.at(exit->child).status = exit->status;
    }
    if (!any_running(children)) break;
    if (!kill_sent && table.now() >= kill_at) {
      for (std::size_t i = 0; i < children.size(); ++i)
        if (children[i].running) {
          table.kill(i);
          killed.push_back(killed_text(children[i], rules.kill_delay));
        }
      kill_sent = true;
    }
    table.wait(rules.poll);
  }
  return killed;
}

std::chrono::steady_clock::duration run_time_limit(std::chrono::seconds given, double horizon_s) {
  // Distributed runs take well under 1 s per simulated second.
  constexpr double kBase = 120.0;               // [s]
  constexpr double kPerSimulatedSecond = 10.0;  // [s per simulated s]
  // steady_clock counts int64 nanoseconds (292 years), and no run lasts a year.
  constexpr double kMax = 365.0 * 24 * 3600;  // [s]
  const double automatic_s = std::min(kMax, kBase + kPerSimulatedSecond * horizon_s);
  const double limit_s = given.count() > 0 ? std::min(double(given.count()), kMax) : automatic_s;
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(limit_s));
}

std::string stop_after_failed_start(std::vector<SupervisedChild>& children, ProcessTable& table,
                                    const SupervisionRules& rules, const std::string& why,
                                    std::vector<std::string>& killed) {
  const std::size_t started = std::size_t(std::count_if(
      children.begin(), children.end(), [](const SupervisedChild& c) { return c.running; }));
  const std::vector<std::string> stopped = stop_all(children, table, rules);
  killed.insert(killed.end(), stopped.begin(), stopped.end());
  return why + "; stopped the " + std::to_string(started) + " process(es) already started";
}

void start_all(const std::vector<PlannedProcess>& processes, std::vector<SupervisedChild>& children,
               ProcessTable& table, const SupervisionRules& rules,
               std::vector<std::string>& killed) {
  std::map<int, std::string> robot_address;  ///< of each consensus-robot started, by robot id
  try {
    for (const PlannedProcess& process : processes) {
      std::vector<std::string> argv = process.argv;
      if (process.robot_address_argument)
        argv.at(*process.robot_address_argument) = robot_address.at(process.robot_id);
      table.start(process, argv);
      if (process.port_pipe)
        robot_address[process.robot_id] = table.reported_address(children.size() - 1);
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(stop_after_failed_start(children, table, rules, e.what(), killed));
  }
}

int launch_exit_code(const std::string& failure) {
  if (failure.empty()) return exit_code::kSuccess;
  return failure == "interrupted" ? exit_code::kInterrupted : exit_code::kFailure;
}

}  // namespace consensus::launcher
