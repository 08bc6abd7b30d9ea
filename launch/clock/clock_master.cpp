// consensus-clock: the lockstep clock master. It admits the robots of the run, grants simulated
// time in windows, watches every robot's progress and heartbeat, and stops the run at the
// horizon or at the first failure.
#include "clock_master.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "consensus/dds/dds.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/run/window.hpp"
#include "consensus/session/session.hpp"

using consensus::session::Session;

using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;
using consensus::scenario::scenario_hash;

namespace consensus::clock {

using run::follow_parent;
using run::install_stop_signals;
using run::keep_freed_memory;
using run::load_scenario_or_log;
using run::log_line;
using run::parent_alive;
using run::resolve_window;
using run::run_tag;
using run::scaled_silence_limit;
using run::seconds_text;
using run::spread;
using run::stop_requested;

namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
namespace wire = dds::wire;

// Hello and Progress of every robot of the scenario, each in its own partition.
dds::Qos robots_qos(const Scenario& scenario) {
  std::vector<int> ids;
  for (const RobotSpec& r : scenario.robots) ids.push_back(r.id);
  return Session::robots_control_reader_qos(ids);
}

/// When this process started (static initialisation, before main and before DDS): the launcher
/// starts the clock first, so "robots ready after" counts from the run's spawn.
const Clock::time_point process_started = Clock::now();

struct RobotState {
  std::size_t dof = 0;  ///< from the scenario
  int malformed = 0;    ///< malformed progress reports received for it
  bool joined = false;  ///< any Hello seen
  bool ready = false;   ///< Hello(ready): its sample streams are matched
  std::int32_t status = wire::kProgressRunning;
  std::int64_t completed = 0;
  Clock::time_point last_heard;
  std::vector<double> q;
  // Real time: the agent's loop figures so far, and the least (receive - send) of its reports
  // = the offset of its clock from this one plus the smallest latency (0 on one host).
  std::int64_t deadline_misses = 0, late_samples = 0, worst_jitter_ns = 0;
  std::optional<std::int64_t> offset_ns;
};

/// How the run ends: a STOP_* reason and its text (what()).
struct RunEnd : std::runtime_error {
  RunEnd(std::int32_t stop_reason, const std::string& text)
      : std::runtime_error(text), reason(stop_reason) {}
  std::int32_t reason;
};

class ClockMaster {
 public:
  ClockMaster(const ClockOptions& options, const Scenario& scenario)
      : options_(options),
        silence_limit_(
            std::max(options.timeouts.silence, scaled_silence_limit(int(scenario.robots.size())))),
        scenario_(scenario),
        window_(resolve_window(scenario, options.window)),
        session_(options.connection, resolve_run_id(options.connection, scenario)),
        peers_(session_.participant),
        senders_(peers_),
        control_qos_(dds::qos::control()),
        grant_writer_(session_.participant, session_.grant, control_qos_),
        stop_writer_(session_.participant, session_.stop, control_qos_),
        grant_monitor_(session_.participant, session_.grant, control_qos_),
        clocks_("the clock", peers_),
        hello_reader_(session_.participant, session_.hello, robots_qos(scenario)),
        progress_reader_(session_.participant, session_.progress, robots_qos(scenario)),
        hello_ready_(hello_reader_),
        wake_(session_.participant),
        waitset_(session_.participant),
        hash_(scenario_hash(scenario)) {
    waitset_.attach(hello_ready_, 1);
    waitset_.attach(wake_, 2);
    for (const RobotSpec& robot : scenario.robots) robots_[robot.id].dof = std::size_t(robot.dof());
    // Agents before protocol 4 said Hello in the default partition, which the reader above
    // does not hear: without this one an old agent would end in a discovery timeout instead of
    // a refusal that names its protocol. Secure runs' permissions allow no such reader (and an
    // old agent there fails its own access control).
    if (!session_.security)
      unpartitioned_hellos_.emplace(session_.participant, session_.hello, control_qos_);
  }

  // Lifecycle: the constructor configures (entities); run() admits the robots, activates (the
  // progress listener, the first grant), runs the supervision to the end of the run, and
  // deactivates (listener gone, stop sent).
  int run() {
    RunEnd end{wire::kStopFailure, ""};
    try {
      admit();
      activate();
      end = supervise();
    } catch (const RunEnd& e) {
      end = e;
    } catch (const std::exception& e) {
      end = {wire::kStopFailure, std::string("clock: ") + e.what()};
    }
    if (end.reason != wire::kStopHorizon) report_reason(end.what());
    deactivate(end);
    if (end.reason == wire::kStopHorizon) {
      if (!options_.quiet) print_progress(true);
      std::cout << "clock: run complete: " << end.what() << std::endl;
      return exit_code::kSuccess;
    }
    log_line(std::string("consensus-clock: run stopped: ") + end.what());
    return end.reason == wire::kStopInterrupted ? exit_code::kInterrupted : exit_code::kFailure;
  }

 private:
  // The launcher reads this from its pipe: the clock knows who stopped responding, while the
  // survivors it stopped only know that they were stopped.
  void report_reason(const std::string& reason) const {
    if (options_.report_fd < 0) return;
    const std::string line = reason + "\n";
    if (::write(options_.report_fd, line.data(), line.size()) < 0) {
      // the launcher is gone or not listening: the reason is in the log anyway
    }
  }

  void deactivate(const RunEnd& end) {
    progress_listener_.reset();  // waits for a call in progress
    stop(end);
  }

  void stop(const RunEnd& end) {
    try {
      const std::string text = end.what();
      wire::Stop message{};
      message.run_id = session_.run_id;
      message.reason = end.reason;
      message.reason_text = wire::borrow(text);
      stop_writer_.write(message);
      // Orphaned (the launcher died): the agents are being stopped by their own SIGTERM.
      if (parent_alive(options_.parent_pid)) dds::wait_for_acks(stop_writer_, 2s);
    } catch (const std::exception& e) {
      log_line(std::string("consensus-clock: could not send stop: ") + e.what());
    }
  }

  std::string interrupted() const {
    return parent_alive(options_.parent_pid) ? "interrupted" : "interrupted (the launcher died)";
  }

  /// Who never appeared, and who appeared but still waits for its neighbours' streams.
  std::string admission_gap() const {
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

  // Each robot id belongs to the participant whose writer spoke for it first (Hello or
  // Progress); anything for that robot from another participant ends the run, naming it.
  void check_sender(const dds::detail::ReaderBase& reader, const dds::SampleInfo& info,
                    std::int32_t robot) {
    try {
      senders_.check(reader, info, robot);
    } catch (const dds::Intruder& e) {
      throw RunEnd{wire::kStopFailure, e.what() + clash_hint()};
    }
  }

  // A second clock of this run (another launch with the same run id) ends it, naming both.
  void check_clocks() {
    try {
      clocks_.check(grant_monitor_);
    } catch (const dds::Intruder& e) {
      throw RunEnd{wire::kStopFailure, e.what() + clash_hint()};
    }
  }

  // Two honest launches meet only when they share a run id; say how that happens.
  std::string clash_hint() const {
    return " (unless that is an intruder: another launch uses run id " + run_tag(session_.run_id) +
           ", i.e. the same --run-id)";
  }

  static void refuse_other_protocol(const wire::Hello& h) {
    try {
      wire::check_protocol(h.robot, h.protocol_version, "the clock");
    } catch (const wire::Malformed& e) {
      throw RunEnd{wire::kStopFailure, std::string(e.what()) + ": refused"};
    }
  }

  void take_hellos() {
    if (unpartitioned_hellos_)
      unpartitioned_hellos_->take([&](const wire::Hello& h, const dds::SampleInfo& info) {
        if (h.run_id != session_.run_id) return;  // a stray process of another run
        refuse_other_protocol(h);
        check_sender(*unpartitioned_hellos_, info, h.robot);  // names the writer: not robot_N's
      });
    hello_reader_.take([&](const wire::Hello& h, const dds::SampleInfo& info) {
      if (h.run_id != session_.run_id) return;  // a stray process of another run
      const auto it = robots_.find(h.robot);
      if (it == robots_.end())
        throw RunEnd{wire::kStopFailure, "robot " + std::to_string(h.robot) +
                                             " joined but is not in scenario '" + scenario_.name +
                                             "'"};
      check_sender(hello_reader_, info, h.robot);
      refuse_other_protocol(h);
      const std::string hash = h.scenario_hash ? h.scenario_hash : "";
      if (hash != hash_)
        throw RunEnd{wire::kStopFailure, "robot " + std::to_string(h.robot) +
                                             " runs another scenario (hash " + hash +
                                             ", the clock has " + hash_ + "): refused"};
      try {
        wire::check_hello(h, session_.run_id, it->second.dof);
      } catch (const wire::Malformed& e) {
        throw RunEnd{wire::kStopFailure, std::string(e.what()) + ": refused"};
      }
      it->second.joined = true;
      if (h.ready) {
        if (!it->second.ready) ++ready_count_;
        it->second.ready = true;
        it->second.last_heard = Clock::now();
      }
    });
  }

  void admit() {
    const auto deadline = Clock::now() + options_.timeouts.discovery;
    while (ready_count_ < robots_.size()) {  // a count: O(1) per wake-up, O(N) in all
      if (stop_requested.load()) throw RunEnd{wire::kStopInterrupted, interrupted()};
      if (Clock::now() > deadline)
        throw RunEnd{wire::kStopFailure, "not all robots ready after " +
                                             seconds_text(options_.timeouts.discovery) + ": " +
                                             admission_gap()};
      check_clocks();
      take_hellos();
      waitset_.wait(5ms);
    }
    started_ = Clock::now();
    last_print_ = started_;
    if (!options_.quiet)
      std::cout
          << "clock: " << robots_.size() << " robots ready after " << std::fixed
          << std::setprecision(2)
          << std::chrono::duration<double>(started_ - process_started).count()
          << " s (DDS discovery "
          << std::chrono::duration_cast<std::chrono::milliseconds>(started_ - created_).count()
          << " ms); "
          << (options_.realtime
                  ? "real time, start in " + seconds_text(std::chrono::milliseconds(
                                                 std::llround(options_.start_lead * 1000)))
                  : "window " + std::to_string(window_) + " steps")
          << std::defaultfloat << std::endl;
    if (options_.realtime)  // the wall time of the run starts at the start instant
      started_ += std::chrono::milliseconds(std::llround(options_.start_lead * 1000));
  }

  void activate() {
    // From here on progress reports are handled where they arrive (Cyclone's receive thread):
    // each one may extend the grant at once, without waking this thread.
    progress_listener_ =
        std::make_unique<dds::DataAvailableListener>(progress_reader_, [this] { on_progress(); });
    std::lock_guard<std::mutex> lock(mutex_);
    if (options_.realtime) {
      // One grant for the whole run: the agents' own loops pace it from the start instant.
      start_ns_ = realtime::monotonic_ns() + std::llround(options_.start_lead * 1e9);
      grant(scenario_.steps);
      return;
    }
    grant(std::min(window_, scenario_.steps));
  }

  std::int64_t slowest() const {
    std::int64_t slowest = scenario_.steps;
    for (const auto& [id, state] : robots_) slowest = std::min(slowest, state.completed);
    return slowest;
  }

  // Callers hold mutex_. Throws RunEnd when a robot reports a failure, when another process
  // speaks for a robot, or after kMalformedLimit malformed reports for one robot (fewer are
  // dropped).
  void take_progress() {
    progress_reader_.take([&](const wire::Progress& p, const dds::SampleInfo& info) {
      const auto it = robots_.find(p.robot);
      if (it == robots_.end()) {
        if (++malformed_unknown_ >= kMalformedLimit)
          throw RunEnd{wire::kStopFailure,
                       std::to_string(malformed_unknown_) + " progress reports for robot " +
                           std::to_string(p.robot) + ", which is not in scenario '" +
                           scenario_.name + "'"};
        return;
      }
      check_sender(progress_reader_, info, p.robot);
      RobotState& state = it->second;
      try {
        wire::check_progress(p, session_.run_id, state.dof, scenario_.steps);
      } catch (const wire::Malformed& e) {
        if (++state.malformed >= kMalformedLimit)
          throw RunEnd{wire::kStopFailure, std::to_string(state.malformed) +
                                               " malformed progress reports from robot " +
                                               std::to_string(p.robot) + ", the last: " + e.what()};
        log_line(std::string("consensus-clock: dropped: ") + e.what());
        return;
      }
      state.completed = std::max(state.completed, std::int64_t(p.completed_step));
      state.status = p.status;
      state.last_heard = Clock::now();
      state.q = wire::progress_q(p);
      if (p.sent_ns > 0) {
        state.deadline_misses = p.deadline_misses;
        state.late_samples = p.late_samples;
        state.worst_jitter_ns = p.worst_jitter_ns;
        const std::int64_t seen = realtime::monotonic_ns() - p.sent_ns;
        state.offset_ns = state.offset_ns ? std::min(*state.offset_ns, seen) : seen;
      }
      if (p.status == wire::kProgressFailed)
        throw RunEnd{wire::kStopFailure,  // the robot's words, as data
                     "robot " + std::to_string(p.robot) + " failed: " + wire::quoted(p.message)};
    });
  }

  // The progress listener, in Cyclone's receive thread: nothing may escape into the C library.
  void on_progress() noexcept {
    std::lock_guard<std::mutex> lock(mutex_);
    if (listener_end_) return;
    try {
      take_progress();
      grant(std::min(slowest() + window_, scenario_.steps));
      if (std::all_of(robots_.begin(), robots_.end(),
                      [](const auto& robot) { return robot.second.status == wire::kProgressDone; }))
        wake_.set();
    } catch (const RunEnd& e) {
      listener_end_ = e;
    } catch (const std::exception& e) {
      listener_end_ = RunEnd{wire::kStopFailure, std::string("clock: ") + e.what()};
    }
    if (listener_end_) try {
        wake_.set();
      } catch (...) {  // the main thread still sees it within one wait
      }
  }

  void grant(std::int64_t until) {
    if (until <= granted_) return;
    granted_ = until;
    wire::Grant message{};
    message.run_id = session_.run_id;
    message.until_step = until;
    message.start_ns = start_ns_;
    grant_writer_.write(message);
  }

  RunEnd supervise() {
    const std::int64_t K = scenario_.steps;
    std::vector<std::intptr_t> triggered;
    auto last_advance = Clock::now();
    std::int64_t last_min = -1;
    while (true) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (listener_end_) return *listener_end_;
        if (stop_requested.load()) return {wire::kStopInterrupted, interrupted()};
        check_clocks();
        take_hellos();
        take_progress();  // normally the listener's job; this keeps a missed call harmless
        bool all_done = true;
        const auto now = Clock::now();
        for (const auto& [id, state] : robots_) {
          if (state.status != wire::kProgressDone) {
            all_done = false;
            if (now - state.last_heard > silence_limit_)
              return {wire::kStopFailure, "robot " + std::to_string(id) + " went silent at step " +
                                              std::to_string(state.completed) + " (no report for " +
                                              seconds_text(silence_limit_) + ": crashed or hung)"};
          }
        }
        if (all_done) {
          std::ostringstream text;
          text << "horizon t = " << scenario_.horizon() << " s reached by all " << robots_.size()
               << " robots";
          return {wire::kStopHorizon, text.str()};
        }
        const std::int64_t least = slowest();
        if (least != last_min) {
          last_min = least;
          last_advance = now;
        } else if (now - last_advance > options_.timeouts.stall) {
          return {wire::kStopFailure, "no robot advanced beyond step " + std::to_string(least) +
                                          " for " + seconds_text(options_.timeouts.stall)};
        }
        grant(std::min(least + window_, K));
        if (!options_.quiet && now - last_print_ > 1s) print_progress(false);
      }
      waitset_.wait(20ms, triggered);
      wake_.take();
    }
  }

  void print_progress(bool final) {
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
    if (!options_.realtime) {
      std::cout << line << std::endl;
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
    std::cout << line << figures << std::endl;
    if (!options_.per_robot) return;
    for (const auto& [id, state] : robots_) {
      std::snprintf(figures, sizeof figures,
                    "clock:   robot %d: step %lld  misses %lld  worst jitter %.3f ms  late %lld"
                    "  offset+latency %.3f ms",
                    id, (long long)state.completed, (long long)state.deadline_misses,
                    double(state.worst_jitter_ns) * 1e-6, (long long)state.late_samples,
                    state.offset_ns ? double(*state.offset_ns) * 1e-6 : 0.0);
      std::cout << figures << std::endl;
    }
  }

  const ClockOptions& options_;
  const std::chrono::milliseconds silence_limit_;  ///< silent this long = dead (scaled with N)
  const Scenario& scenario_;
  std::int64_t window_;
  Session session_;
  dds::PeerDirectory peers_;      ///< names intruders; created here, read by the listener too
  dds::ParticipantPins senders_;  ///< which participant speaks for which robot
  dds::Qos control_qos_;
  dds::Writer<wire::Grant> grant_writer_;
  dds::Writer<wire::Stop> stop_writer_;
  /// Reads the grant topic only to see who else writes it: created after grant_writer_, it
  /// matches that local writer first, so any other writer is a second clock of the same run.
  dds::Reader<wire::Grant> grant_monitor_;
  dds::SoleWriter clocks_;
  dds::Reader<wire::Hello> hello_reader_;
  /// Plain runs: Hellos in the default partition, i.e. from agents before protocol 4.
  std::optional<dds::Reader<wire::Hello>> unpartitioned_hellos_;
  std::size_t ready_count_ = 0;  ///< robots whose Hello(ready) arrived
  dds::Reader<wire::Progress> progress_reader_;
  dds::ReadCondition hello_ready_;
  dds::GuardCondition wake_;  ///< set by the progress listener: all done, or a failure
  dds::WaitSet waitset_;
  std::string hash_;
  std::map<int, RobotState> robots_;
  static constexpr int kMalformedLimit = 3;
  int malformed_unknown_ = 0;  ///< progress reports for robots not in the scenario
  std::int64_t granted_ = 0;
  std::int64_t start_ns_ = 0;  ///< real time: the common start instant (0: lockstep)
  Clock::time_point created_ = Clock::now(), started_, last_print_;

  std::mutex mutex_;  ///< guards robots_ and the grant, shared with the progress listener
  std::optional<RunEnd> listener_end_;  ///< a failure seen by the listener
  std::unique_ptr<dds::DataAvailableListener> progress_listener_;
};

}  // namespace

int run_clock(const ClockOptions& options) {
  install_stop_signals();
  keep_freed_memory();
  if (!follow_parent(options.parent_pid)) {
    log_line("consensus-clock: the launcher (pid " + std::to_string(options.parent_pid) +
             ") is gone");
    return exit_code::kInterrupted;
  }
  const std::optional<Scenario> scenario =
      load_scenario_or_log(options.scenario_file, "consensus-clock", options.max_steps);
  if (!scenario) return exit_code::kBadInput;
  if (options.realtime)  // its leases and acks must not starve behind the FIFO agents
    realtime::apply_host_settings({});
  try {
    ClockMaster clock(options, *scenario);
    return clock.run();
  } catch (const std::exception& e) {
    log_line(std::string("consensus-clock: ") + e.what());
    return exit_code::kFailure;
  }
}

}  // namespace consensus::clock
