#pragma once
// Real time (docs/hardware.md, "Real-time mode"): a periodic loop from the clock's start
// instant. Cycle k starts at its deadline start + k T (or, for a link robot, when its State k
// arrives: the robot's clock paces it), sends sample k, hands the agent what arrived before the
// cycle began and computes tau_k. A neighbour sample that is not there by then is late: the
// agent holds the newest earlier one and counts it, so what a cycle computes depends only on
// what arrived before it began, and a run whose samples all arrive in time computes the
// lockstep bits.
//
// Threads: the transport's events only move arrived samples into each in-edge's inbox,
// stamped; the main thread runs the loop and alone touches the agent.
#include <cstdint>
#include <deque>
#include <optional>
#include <utility>
#include <vector>

#include "consensus/process/agent_run.hpp"
#include "consensus/realtime/realtime.hpp"

namespace consensus::process {

/// The time the loop runs on: the run's reference clock (realtime::ReferenceTime, the clock
/// host's CLOCK_MONOTONIC) in nanoseconds, the base of the start instant, the deadlines, the
/// send stamps and the receive stamps alike, so that latencies and lateness compare instants
/// of one clock whatever host the sender ran on. The host's clock, or a test's.
class Timebase {
 public:
  virtual ~Timebase() = default;
  virtual std::int64_t now_ns() = 0;
  /// Returns at the reference instant `deadline_ns` at the earliest.
  virtual void sleep_until_ns(std::int64_t deadline_ns) = 0;
  /// A stamp taken on this host's own CLOCK_MONOTONIC (a link robot's state arrival and
  /// command departure, realtime::monotonic_ns()) on the reference clock.
  virtual std::int64_t from_host_clock(std::int64_t host_ns) { return host_ns; }
  /// How this host's CLOCK_MONOTONIC is read as the reference (for the robot's metrics);
  /// none: the clock of a test.
  virtual std::optional<realtime::ReferenceTime> reference() const { return std::nullopt; }
};

/// This host's CLOCK_MONOTONIC converted to the run's reference clock by the offset the
/// launcher measured (0 on the clock's host, or a run on one host).
class HostTimebase final : public Timebase {
 public:
  explicit HostTimebase(realtime::ReferenceTime reference = {}) : reference_(reference) {}
  std::int64_t now_ns() override { return reference_.now_ns(); }
  void sleep_until_ns(std::int64_t deadline_ns) override {
    realtime::sleep_until_ns(reference_.to_local(deadline_ns));
  }
  std::int64_t from_host_clock(std::int64_t host_ns) override {
    return reference_.to_reference(host_ns);
  }
  std::optional<realtime::ReferenceTime> reference() const override { return reference_; }

 private:
  realtime::ReferenceTime reference_;
};

class Pacer final : public AgentRun {
 public:
  /// Robot `robot` of `scenario` as `agent` (sampled-data control: throws std::logic_error,
  /// naming it, for continuous control), paced by `time`. `host` is what the host granted the
  /// process (for the metrics).
  Pacer(const scenario::Scenario& scenario, int robot, method::Agent& agent, plant::LinkRobot* link,
        Transport& transport, const RunSettings& settings, Timebase& time,
        realtime::HostGrant host);

 private:
  struct Inbox {
    std::vector<method::Sample> samples;   ///< arrived, not yet given to the agent
    std::vector<std::int64_t> arrived;     ///< when each of them arrived [ns]
    std::vector<std::int64_t> latency_of;  ///< the one-way latency of each of them [ns]
    realtime::Distribution latency;        ///< one-way latency of the in-edge's messages [ns]
    /// (step, latency) of the samples given to the agent that a later row may still use
    /// (main thread only).
    std::deque<std::pair<std::int64_t, std::int64_t>> delivered;
  };

  /// The one-way latency of a message [ns]: its arrival here (`arrived_ns`) minus the sender's
  /// stamp at its write (`sent_ns`, AgentSample.sent_ns). The one place where a receive instant
  /// meets a send stamp (the summary's figures and run.mcap's measured_latency alike); both are
  /// on the run's reference clock (Timebase), so the difference holds across hosts.
  std::int64_t one_way_latency_ns(std::int64_t arrived_ns, std::int64_t sent_ns) const {
    return arrived_ns - sent_ns;
  }
  /// Per in-edge, the latency of the sample the agent used at its last step (the initial
  /// history: sample 0's), run::kNoLatency if not measured; for the edge rows (docs/recording.md).
  const std::vector<std::int64_t>& used_latencies();

  void compute() override;
  std::optional<run::RealtimeReport> realtime_report() const override;
  std::int64_t send_stamp_ns() const override { return time_.now_ns(); }
  void add_timing(ProgressReport& report) const override;
  void on_samples(std::size_t in_edge) noexcept override;
  void on_grants() noexcept override {}  // the main thread takes the one grant
  /// What arrived by `cutoff` goes into the agent's delay queues.
  void deliver_inbox(std::int64_t cutoff);
  /// Waits for the start instant, sends sample 0 and waits for the neighbours' ones.
  std::int64_t await_start();

  Timebase& time_;
  realtime::HostGrant host_;
  std::vector<Inbox> inboxes_;               ///< per in-edge
  std::vector<std::int64_t> used_latency_;   ///< used_latencies()' result
  std::optional<realtime::LoopStats> loop_;  ///< the loop's figures
};

}  // namespace consensus::process
