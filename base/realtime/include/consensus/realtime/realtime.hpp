#pragma once
// What every real-time loop of the project shares (the agents' periodic loop, consensus-robot
// on its own clock): the CLOCK_MONOTONIC time base, absolute-deadline sleeps, the figures of a
// periodic loop (deadline misses, period jitter, per-edge latency) and the host settings
// (SCHED_FIFO, mlockall, CPU affinity, an idle-state limit) a real-time process asks for.
// docs/hardware.md, "Real-time hosts", says how to read the figures.
#include <cstdint>
#include <string>
#include <vector>

namespace consensus::realtime {

/// CLOCK_MONOTONIC in nanoseconds: this host's clock, which a real-time run's reference time
/// (ReferenceTime) is converted from and to.
std::int64_t monotonic_ns();

/// The run's time base seen from one host. A real-time run times everything (the start
/// instant, the deadlines, the send stamps on the wire) on one reference clock: the
/// CLOCK_MONOTONIC of the clock's host. Another PC's CLOCK_MONOTONIC counts from its own boot,
/// so it differs from the reference by an offset, which the launcher measures (docs/hardware.md,
/// "Several hosts") and hands to every process of that host; each then converts through this
/// one type: the reference instants it is given into its own clock (to_local) and its own
/// instants into the reference (to_reference). On the clock's host the offset is 0.
class ReferenceTime {
 public:
  ReferenceTime() = default;
  /// `offset_ns`: this host's CLOCK_MONOTONIC minus the reference's, known to within
  /// +-`uncertainty_ns`.
  ReferenceTime(std::int64_t offset_ns, std::int64_t uncertainty_ns)
      : offset_ns_(offset_ns), uncertainty_ns_(uncertainty_ns) {}
  std::int64_t offset_ns() const { return offset_ns_; }
  std::int64_t uncertainty_ns() const { return uncertainty_ns_; }
  /// The instant of this host's CLOCK_MONOTONIC that is `reference_ns` on the reference clock.
  std::int64_t to_local(std::int64_t reference_ns) const { return reference_ns + offset_ns_; }
  /// The reference clock's reading at this host's CLOCK_MONOTONIC instant `local_ns`.
  std::int64_t to_reference(std::int64_t local_ns) const { return local_ns - offset_ns_; }
  /// The reference clock now.
  std::int64_t now_ns() const;

 private:
  std::int64_t offset_ns_ = 0, uncertainty_ns_ = 0;
};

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
  /// Keep every CPU out of idle states that take longer than this to leave [us] (a PM QoS
  /// request on /dev/cpu_dma_latency, held until the process exits; -1: no request). A loop
  /// that sleeps between its cycles otherwise wakes from deep C-states, 0.1-1 ms on desktop
  /// processors; 0 is what cyclictest holds.
  int idle_exit_latency_us = 0;
};

/// What the host granted, and one line for each refusal ("SCHED_FIFO not permitted
/// (Operation not permitted): running at normal priority").
struct HostGrant {
  bool fifo = false, locked = false, pinned = false;
  /// The idle-state limit is held. It binds only where a cpuidle driver chooses the idle
  /// states: `cpuidle_driver` is that driver's name ("intel_idle", "acpi_idle"), or "none"
  /// (a VM without one halts its vCPUs, and the hypervisor decides when they run again).
  bool idle_limited = false;
  int idle_exit_latency_us = -1;
  std::string cpuidle_driver;
  std::vector<std::string> refused;
  /// "SCHED_FIFO, memory locked, pinned to a CPU, idle exit latency <= 0 us (intel_idle)" or
  /// "normal priority, memory not locked".
  std::string summary() const;
};

/// Applies `request` to the calling process (SCHED_FIFO and affinity to the calling thread,
/// which threads created later inherit; the idle-state limit to the whole machine, for as long
/// as the process lives). Never fails: what is not permitted is listed.
HostGrant apply_host_settings(const HostRequest& request);

/// What apply_host_settings would refuse, found without keeping anything (the calling process
/// is put back to normal scheduling, no idle-state limit stays): for a launcher that says so
/// once for all its children.
HostGrant probe_host_settings(const HostRequest& request);

}  // namespace consensus::realtime
