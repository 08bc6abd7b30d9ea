#pragma once
// What the clock master needs from the network, and nothing more: the robots' Hello and
// progress reports in, grants and the stop out, and whether another clock speaks for this run.
// The supervision (Supervisor) runs over this interface; consensus-clock implements it on its
// DDS session, the tests with a fake.
//
// Threads: a transport calls ClockEvents from a thread of its own (DDS: the receive thread);
// every other call comes from the caller's threads, one at a time.
#include <chrono>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace consensus::clock {

/// A peer that ends the run (an intruder, a second clock, another protocol, a malformed
/// Hello): what() is the reason as the run's end names it.
struct Refused : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// A robot of this run says it exists (`ready` false) or that its streams are matched.
struct Hello {
  int robot = 0;
  bool ready = false;
  std::string scenario_hash;
};

enum class RobotStatus { Running, Done, Failed };

/// A robot's progress report. For a robot of the scenario the transport has checked it in
/// form; `malformed` not empty: it was not (the text says why), the rest is unset.
struct Progress {
  int robot = 0;
  std::int64_t completed_step = 0;
  RobotStatus status = RobotStatus::Running;
  std::string message;  ///< the robot's words, quoted and escaped (printable as data)
  std::vector<double> q;
  /// Real time: the agent's loop figures and its send instant (CLOCK_MONOTONIC, 0: none).
  std::int64_t deadline_misses = 0, late_samples = 0, worst_jitter_ns = 0, sent_ns = 0;
  std::string malformed;
};

enum class StopReason { Horizon, Failure, Interrupted };

class ClockEvents {
 public:
  virtual ~ClockEvents() = default;
  virtual void on_progress() noexcept = 0;
};

/// Every call may throw Refused (see there) or std::exception for a fault of the network.
class ClockTransport {
 public:
  virtual ~ClockTransport() = default;
  /// Hellos of this run's robots (strays of other runs are not delivered).
  virtual void take_hellos(const std::function<void(const Hello&)>& each) = 0;
  virtual void take_progress(const std::function<void(const Progress&)>& each) = 0;
  /// Throws Refused if another clock speaks for this run.
  virtual void check_other_clocks() = 0;
  /// From now on calls `events` when progress arrives; nullptr: no more calls (returns once a
  /// call in progress is done).
  virtual void listen(ClockEvents* events) = 0;
  /// Lets the robots step up to `until_step`; real time: from the start instant `start_ns`.
  virtual void grant(std::int64_t until_step, std::int64_t start_ns) = 0;
  /// Ends the run for every robot; waits at most `delivery` for their acknowledgements.
  virtual void stop(StopReason reason, const std::string& text,
                    std::chrono::milliseconds delivery) = 0;
  /// Returns when wake() was called or a Hello arrived since the last return, or after `limit`.
  virtual void wait(std::chrono::milliseconds limit) = 0;
  virtual void wake() = 0;
};

}  // namespace consensus::clock
