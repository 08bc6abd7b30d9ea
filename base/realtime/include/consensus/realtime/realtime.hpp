#pragma once
// What every real-time loop of the project shares (the agents' periodic loop, consensus-robot
// on its own clock): the CLOCK_MONOTONIC time base, absolute-deadline sleeps, the figures of a
// periodic loop (deadline misses, period jitter, per-edge latency) and the host settings
// (SCHED_FIFO, mlockall, CPU affinity) a real-time process asks for. docs/hardware.md, "Real-time
// hosts", says how to read the figures.
#include <cstdint>
#include <string>
#include <vector>

namespace consensus::realtime {

/// CLOCK_MONOTONIC in nanoseconds: the one time base of a real-time run on one host (the start
/// instant, deadlines and the send stamps that latencies are measured against).
std::int64_t monotonic_ns();

/// Sleeps until the absolute CLOCK_MONOTONIC instant `deadline_ns` (clock_nanosleep with
/// TIMER_ABSTIME, so a late wake-up never shifts the later deadlines); returns at once for a
/// past deadline. Returns early only if `stop` (optional) becomes nonzero: a signal cuts the
/// sleep short, and the sleep then resumes unless asked to stop.
void sleep_until_ns(std::int64_t deadline_ns, const volatile int* stop = nullptr);

/// Values (nanoseconds) of which p50/p99/max are reported. Keeps every value: a 20 s run at
/// 1 kHz is 20 000 of them per series, 160 kB.
class Distribution {
 public:
  void reserve(std::size_t n) { values_.reserve(n); }
  void add(std::int64_t ns);
  std::size_t count() const { return values_.size(); }
  std::int64_t max() const { return max_; }
  /// The q-quantile (0..1) by the nearest rank; 0 when empty. Sorts a copy.
  std::int64_t quantile(double q) const;

 private:
  std::vector<std::int64_t> values_;
  std::int64_t max_ = 0;
};

/// The timing of one periodic loop with period `period_ns`, fed once per cycle.
class LoopStats {
 public:
  explicit LoopStats(std::int64_t period_ns, std::size_t expected_cycles = 0);
  /// Cycle k started at `start_ns` (its deadline, or the arrival of the device's state that
  /// paces it) and finished its work at `done_ns`. The work is a deadline miss when it ends
  /// after the next cycle's start was due (start + period). Jitter is |start_k - start_{k-1} -
  /// period|: how far the cycle's period deviates from the nominal one; for a host-paced loop
  /// `wake_ns` (when the thread actually ran) is used in place of the start.
  void cycle(std::int64_t start_ns, std::int64_t wake_ns, std::int64_t done_ns);
  std::int64_t cycles() const { return cycles_; }
  std::int64_t deadline_misses() const { return misses_; }
  const Distribution& jitter() const { return jitter_; }
  const Distribution& wake_latency() const { return wake_latency_; }
  std::int64_t period_ns() const { return period_ns_; }

 private:
  std::int64_t period_ns_;
  std::int64_t cycles_ = 0, misses_ = 0;
  std::int64_t previous_wake_ = -1;
  Distribution jitter_, wake_latency_;
};

/// What a real-time process asks of its host.
struct HostRequest {
  bool fifo = true;         ///< SCHED_FIFO at `priority`
  int priority = 80;        ///< 1..99
  bool lock_memory = true;  ///< mlockall(MCL_CURRENT | MCL_FUTURE)
  int cpu = -1;             ///< pin to this CPU (-1: no affinity)
};

/// What the host granted, and one line for each refusal ("SCHED_FIFO not permitted
/// (Operation not permitted): running at normal priority").
struct HostGrant {
  bool fifo = false, locked = false, pinned = false;
  std::vector<std::string> refused;
  /// "SCHED_FIFO 80, memory locked, CPU 1" or "normal priority, memory not locked".
  std::string summary() const;
};

/// Applies `request` to the calling process (SCHED_FIFO and affinity to the calling thread,
/// which threads created later inherit). Never fails: what is not permitted is listed.
HostGrant apply_host_settings(const HostRequest& request);

/// What apply_host_settings would refuse, found without keeping anything (the calling process
/// is put back to normal scheduling): for a launcher that says so once for all its children.
HostGrant probe_host_settings(const HostRequest& request);

}  // namespace consensus::realtime
