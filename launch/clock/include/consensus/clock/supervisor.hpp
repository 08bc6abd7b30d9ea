#pragma once
// The clock master's supervision of a run over a ClockTransport: it admits the robots, grants
// simulated time in windows beyond the slowest robot (lockstep) or the whole run from one start
// instant (real time), watches every robot's progress and heartbeat, and stops the run at the
// horizon or at the first failure, naming its cause.
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "consensus/clock/clock_transport.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/run/connection.hpp"
#include "consensus/run/timeouts.hpp"
#include "consensus/run/window.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::clock {

namespace timing {
using std::chrono::milliseconds;
/// Admission: the longest wait between two looks for Hellos (each Hello wakes it earlier).
inline constexpr milliseconds kAdmissionPoll{5};
/// Supervision: the longest wait between two rounds of checks (silence, stall, a second
/// clock); progress itself is handled where it arrives.
inline constexpr milliseconds kSupervisionPoll{20};
/// A progress line at most this often: readable, and cheap next to the run.
inline constexpr milliseconds kProgressLineEvery{1000};
/// How long the stop waits for the robots' acknowledgements: a busy host's acks come in well
/// under it, and a robot that never acknowledges must not hold the clock's exit up.
inline constexpr milliseconds kStopDelivery{2000};
}  // namespace timing

struct SupervisorSettings {
  std::int64_t window = 1;  ///< resolve_window
  run::Timeouts timeouts;
  std::chrono::milliseconds silence_limit{1500};  ///< a robot silent this long has died
  bool quiet = false;                             ///< no progress lines
  bool realtime = false;
  double start_lead = std::chrono::duration<double>(run::kDefaultStartLead)
                          .count();  ///< real time: the start instant this long after admission [s]
  bool per_robot = false;            ///< real time: a progress line per robot too
  long parent_pid = 0;               ///< the launcher's pid (0: started by hand)
  /// When the process started: "robots ready after" counts from the run's spawn.
  std::chrono::steady_clock::time_point process_started = std::chrono::steady_clock::now();
  /// Told the reason of a run that ends other than at the horizon, before the stop is sent
  /// (the launcher's pipe: the clock knows who stopped responding, the survivors it stops
  /// only know that they were stopped).
  std::function<void(const std::string&)> report_reason;
};

/// How the run ended: the stop sent, and its text. A value, not an error::Error: every end,
/// the horizon included, is a result the supervisor has already told the robots (the stop is
/// sent), so there is nothing left to throw; it stays the clock's own, read only by
/// consensus-clock's main, which turns it into its exit status.
struct RunEnd {
  StopReason reason = StopReason::Failure;
  std::string text;
};

class Supervisor final : private ClockEvents {
 public:
  /// Progress lines go to `out`.
  Supervisor(const scenario::Scenario& scenario, ClockTransport& transport,
             const SupervisorSettings& settings, std::ostream& out);
  ~Supervisor() override;

  /// The whole run, stop included; never throws.
  RunEnd run();

  /// The grant given last (for tests and the final line).
  std::int64_t granted() const;

 private:
  using Clock = std::chrono::steady_clock;
  struct RobotState {
    std::size_t dof = 0;
    int malformed = 0;  ///< malformed progress reports received for it
    bool joined = false;
    bool ready = false;
    RobotStatus status = RobotStatus::Running;
    std::int64_t completed = 0;
    Clock::time_point last_heard;
    std::vector<double> q;
    // Real time: the agent's loop figures so far, and the least (receive - send) of its
    // reports: their smallest latency, both stamps on the run's reference clock (this
    // host's; realtime::ReferenceTime), so only as good as the agent host's conversion.
    std::int64_t deadline_misses = 0, late_samples = 0, worst_jitter_ns = 0;
    std::optional<std::int64_t> report_latency_ns;
  };

  void on_progress() noexcept override;
  void admit();
  void activate();
  RunEnd supervise();
  void take_hellos();
  void take_progress();
  void grant(std::int64_t until);
  std::int64_t slowest() const;
  std::string admission_gap() const;
  std::string interrupted() const;
  void print_progress(bool final);

  const scenario::Scenario& scenario_;
  ClockTransport& transport_;
  const SupervisorSettings settings_;
  std::ostream& out_;
  const std::string hash_;
  std::map<int, RobotState> robots_;
  std::size_t ready_count_ = 0;
  static constexpr int kMalformedLimit = 3;  ///< malformed reports (per robot) end the run
  int malformed_unknown_ = 0;                ///< progress reports for robots not in the scenario
  std::int64_t granted_ = 0;
  std::int64_t start_ns_ = 0;  ///< real time: the common start instant (0: lockstep)
  Clock::time_point created_ = Clock::now(), started_, last_print_;

  mutable std::mutex mutex_;  ///< guards robots_ and the grant, shared with the events
  std::optional<RunEnd> listener_end_;
};

}  // namespace consensus::clock
