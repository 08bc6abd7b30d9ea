#include "consensus/clock/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <sstream>

#include "consensus/realtime/realtime.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/run_output.hpp"

namespace consensus::clock {

namespace {

/// Ends the run from inside the supervision (the stop's reason and text).
struct Ended {
  RunEnd end;
};

}  // namespace

Supervisor::Supervisor(const scenario::Scenario& scenario, ClockTransport& transport,
                       const SupervisorSettings& settings, std::ostream& out)
    : scenario_(scenario),
      transport_(transport),
      settings_(settings),
      out_(out),
      hash_(scenario::scenario_hash(scenario)) {
  for (const scenario::RobotSpec& robot : scenario.robots)
    robots_[robot.id].dof = std::size_t(robot.dof());
}

Supervisor::~Supervisor() { transport_.listen(nullptr); }

std::int64_t Supervisor::granted() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return granted_;
}

// Lifecycle: admits the robots, activates (the progress events, the first grant), supervises
// to the end of the run, and deactivates (events gone, stop sent).
RunEnd Supervisor::run() {
  RunEnd end{StopReason::Failure, ""};
  try {
    admit();
    activate();
    end = supervise();
  } catch (const Ended& e) {
    end = e.end;
  } catch (const Refused& e) {
    end = {StopReason::Failure, e.what()};
  } catch (const std::exception& e) {
    end = {StopReason::Failure, std::string("clock: ") + e.what()};
  }
  if (end.reason != StopReason::Horizon && settings_.report_reason)
    settings_.report_reason(end.text);
  transport_.listen(nullptr);  // waits for a call in progress
  try {
    // Orphaned (the launcher died): the agents are being stopped by their own SIGTERM.
    transport_.stop(end.reason, end.text,
                    run::parent_alive(settings_.parent_pid) ? timing::kStopDelivery
                                                            : std::chrono::milliseconds(0));
  } catch (const std::exception& e) {
    run::log_line(std::string("consensus-clock: could not send stop: ") + e.what());
  }
  if (end.reason == StopReason::Horizon && !settings_.quiet) print_progress(true);
  return end;
}

std::string Supervisor::interrupted() const {
  return run::parent_alive(settings_.parent_pid) ? "interrupted"
                                                 : "interrupted (the launcher died)";
}

/// Who never appeared, and who appeared but still waits for its neighbours' streams.
std::string Supervisor::admission_gap() const {
  std::string absent, waiting;
  for (const auto& [id, state] : robots_) {
    if (!state.joined)
      absent += (absent.empty() ? "" : ", ") + std::to_string(id);
    else if (!state.ready)
      waiting += (waiting.empty() ? "" : ", ") + std::to_string(id);
  }
  std::string text;
  if (!absent.empty()) text = "robot(s) " + absent + " never joined";
  if (!waiting.empty())
    text += (text.empty() ? "" : "; ") + std::string("robot(s) ") + waiting +
            " joined but still wait for their neighbours' sample streams";
  return text;
}

void Supervisor::take_hellos() {
  transport_.take_hellos([&](const Hello& h) {
    const auto it = robots_.find(h.robot);
    if (it == robots_.end())
      throw Ended{{StopReason::Failure, "robot " + std::to_string(h.robot) +
                                            " joined but is not in scenario '" + scenario_.name +
                                            "'"}};
    if (h.scenario_hash != hash_)
      throw Ended{{StopReason::Failure, "robot " + std::to_string(h.robot) +
                                            " runs another scenario (hash " + h.scenario_hash +
                                            ", the clock has " + hash_ + "): refused"}};
    it->second.joined = true;
    if (h.ready) {
      if (!it->second.ready) ++ready_count_;
      it->second.ready = true;
      it->second.last_heard = Clock::now();
    }
  });
}

void Supervisor::admit() {
  const auto deadline = Clock::now() + settings_.timeouts.discovery;
  while (ready_count_ < robots_.size()) {  // a count: O(1) per wake-up, O(N) in all
    if (run::stop_requested.load()) throw Ended{{StopReason::Interrupted, interrupted()}};
    if (Clock::now() > deadline)
      throw Ended{{StopReason::Failure, "not all robots ready after " +
                                            run::seconds_text(settings_.timeouts.discovery) + ": " +
                                            admission_gap()}};
    transport_.check_other_clocks();
    take_hellos();
    transport_.wait(timing::kAdmissionPoll);
  }
  started_ = Clock::now();
  last_print_ = started_;
  const auto lead = std::chrono::milliseconds(std::llround(settings_.start_lead * 1000));
  if (!settings_.quiet)
    out_ << "clock: " << robots_.size() << " robots ready after " << std::fixed
         << std::setprecision(2)
         << std::chrono::duration<double>(started_ - settings_.process_started).count()
         << " s (DDS discovery "
         << std::chrono::duration_cast<std::chrono::milliseconds>(started_ - created_).count()
         << " ms); "
         << (settings_.realtime ? "real time, start in " + run::seconds_text(lead)
                                : "window " + std::to_string(settings_.window) + " steps")
         << std::defaultfloat << std::endl;
  if (settings_.realtime) started_ += lead;  // the wall time of the run starts at the start
}

void Supervisor::activate() {
  // From here on progress reports are handled where they arrive: each one may extend the
  // grant at once, without waking the main thread.
  transport_.listen(this);
  std::lock_guard<std::mutex> lock(mutex_);
  if (settings_.realtime) {
    // One grant for the whole run: the agents' own loops pace it from the start instant.
    start_ns_ = realtime::monotonic_ns() + std::llround(settings_.start_lead * 1e9);
    grant(scenario_.steps);
    return;
  }
  grant(std::min(settings_.window, scenario_.steps));
}

std::int64_t Supervisor::slowest() const {
  std::int64_t slowest = scenario_.steps;
  for (const auto& [id, state] : robots_) slowest = std::min(slowest, state.completed);
  return slowest;
}

// Callers hold mutex_. Throws Ended when a robot reports a failure, or after kMalformedLimit
// malformed reports for one robot (fewer are dropped); the transport throws Refused when
// another process speaks for a robot.
void Supervisor::take_progress() {
  transport_.take_progress([&](const Progress& p) {
    const auto it = robots_.find(p.robot);
    if (it == robots_.end()) {
      if (++malformed_unknown_ >= kMalformedLimit)
        throw Ended{
            {StopReason::Failure, std::to_string(malformed_unknown_) +
                                      " progress reports for robot " + std::to_string(p.robot) +
                                      ", which is not in scenario '" + scenario_.name + "'"}};
      return;
    }
    RobotState& state = it->second;
    if (!p.malformed.empty()) {
      if (++state.malformed >= kMalformedLimit)
        throw Ended{{StopReason::Failure,
                     std::to_string(state.malformed) + " malformed progress reports from robot " +
                         std::to_string(p.robot) + ", the last: " + p.malformed}};
      run::log_line("consensus-clock: dropped: " + p.malformed);
      return;
    }
    state.completed = std::max(state.completed, p.completed_step);
    state.status = p.status;
    state.last_heard = Clock::now();
    state.q = p.q;
    if (p.sent_ns > 0) {
      state.deadline_misses = p.deadline_misses;
      state.late_samples = p.late_samples;
      state.worst_jitter_ns = p.worst_jitter_ns;
      const std::int64_t seen = realtime::monotonic_ns() - p.sent_ns;
      state.report_latency_ns =
          state.report_latency_ns ? std::min(*state.report_latency_ns, seen) : seen;
    }
    if (p.status == RobotStatus::Failed)
      throw Ended{{StopReason::Failure,  // the robot's words, as data
                   "robot " + std::to_string(p.robot) + " failed: " + p.message}};
  });
}

// Nothing may escape into the transport (DDS: the C library).
void Supervisor::on_progress() noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  if (listener_end_) return;
  try {
    take_progress();
    grant(std::min(slowest() + settings_.window, scenario_.steps));
    if (std::all_of(robots_.begin(), robots_.end(),
                    [](const auto& robot) { return robot.second.status == RobotStatus::Done; }))
      transport_.wake();
  } catch (const Ended& e) {
    listener_end_ = e.end;
  } catch (const Refused& e) {
    listener_end_ = RunEnd{StopReason::Failure, e.what()};
  } catch (const std::exception& e) {
    listener_end_ = RunEnd{StopReason::Failure, std::string("clock: ") + e.what()};
  }
  if (listener_end_) try {
      transport_.wake();
    } catch (...) {  // the main thread still sees it within one wait
    }
}

void Supervisor::grant(std::int64_t until) {
  if (until <= granted_) return;
  granted_ = until;
  transport_.grant(until, start_ns_);
}

RunEnd Supervisor::supervise() {
  const std::int64_t K = scenario_.steps;
  auto last_advance = Clock::now();
  std::int64_t last_min = -1;
  while (true) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (listener_end_) return *listener_end_;
      if (run::stop_requested.load()) return {StopReason::Interrupted, interrupted()};
      transport_.check_other_clocks();
      take_hellos();
      take_progress();  // normally the events' job; this keeps a missed call harmless
      bool all_done = true;
      const auto now = Clock::now();
      for (const auto& [id, state] : robots_) {
        if (state.status != RobotStatus::Done) {
          all_done = false;
          if (now - state.last_heard > settings_.silence_limit)
            return {StopReason::Failure, "robot " + std::to_string(id) + " went silent at step " +
                                             std::to_string(state.completed) + " (no report for " +
                                             run::seconds_text(settings_.silence_limit) +
                                             ": crashed or hung)"};
        }
      }
      if (all_done) {
        std::ostringstream text;
        text << "horizon t = " << scenario_.horizon() << " s reached by all " << robots_.size()
             << " robots";
        return {StopReason::Horizon, text.str()};
      }
      const std::int64_t least = slowest();
      if (least != last_min) {
        last_min = least;
        last_advance = now;
      } else if (now - last_advance > settings_.timeouts.stall) {
        return {StopReason::Failure, "no robot advanced beyond step " + std::to_string(least) +
                                         " for " + run::seconds_text(settings_.timeouts.stall)};
      }
      grant(std::min(least + settings_.window, K));
      if (!settings_.quiet && now - last_print_ > timing::kProgressLineEvery) print_progress(false);
    }
    transport_.wait(timing::kSupervisionPoll);
  }
}

void Supervisor::print_progress(bool final) {
  last_print_ = Clock::now();
  const double sim = double(slowest()) * scenario_.step;
  const double wall = std::chrono::duration<double>(last_print_ - started_).count();
  // Spread of the latest reports (robots report at slightly different steps).
  const std::size_t dof = robots_.begin()->second.q.size();
  std::vector<const std::vector<double>*> reported;
  for (const auto& [id, state] : robots_)
    if (state.q.size() == dof) reported.push_back(&state.q);
  const double spread = run::spread(
      reported.size(), dof, [&](std::size_t i, std::size_t k) { return (*reported[i])[k]; });
  char line[160];
  std::snprintf(line, sizeof line, "clock: t = %7.2f / %.2f s  %6.1fx real time  spread %.3e%s",
                sim, scenario_.horizon(), wall > 0 ? sim / wall : 0.0, spread,
                final ? "  (final)" : "");
  if (!settings_.realtime) {
    out_ << line << std::endl;
    return;
  }
  std::int64_t misses = 0, late = 0, jitter = 0;
  for (const auto& [id, state] : robots_) {
    misses += state.deadline_misses;
    late += state.late_samples;
    jitter = std::max(jitter, state.worst_jitter_ns);
  }
  char figures[160];
  std::snprintf(figures, sizeof figures,
                "  deadline misses %lld  worst jitter %.3f ms  late samples %lld",
                (long long)misses, double(jitter) * 1e-6, (long long)late);
  out_ << line << figures << std::endl;
  if (!settings_.per_robot) return;
  for (const auto& [id, state] : robots_) {
    std::snprintf(figures, sizeof figures,
                  "clock:   robot %d: step %lld  misses %lld  worst jitter %.3f ms  late %lld"
                  "  report latency %.3f ms",
                  id, (long long)state.completed, (long long)state.deadline_misses,
                  double(state.worst_jitter_ns) * 1e-6, (long long)state.late_samples,
                  state.report_latency_ns ? double(*state.report_latency_ns) * 1e-6 : 0.0);
    out_ << figures << std::endl;
  }
}

}  // namespace consensus::clock
