#pragma once
// What one robot's agent needs from the network, and nothing more: its samples out on its
// out-edges, its in-neighbours' samples in, and the clock (hello, progress, grants, stop).
// The agent's stepping (lockstep) and pacing (real time) run over this interface; the DDS
// processes implement it on their session, and the tests with a fake.
//
// Edges are indices: out-edge i is the i-th edge leaving this robot in the scenario's order of
// edges, in-edge j the j-th in-neighbour in ascending id (Agent::in_neighbours()).
//
// Threads: a transport calls its TransportEvents from a thread of its own (DDS: the receive
// thread), each call for one in-edge or for the grants; every other call comes from the
// caller's threads, one at a time (the agent serialises them).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace consensus::process {

/// Consecutive samples of one robot from `first_step` on, as one message carries them. The
/// values are borrowed (valid during the call that hands the batch over).
struct SampleBatch {
  int robot = 0;  ///< the sender the message names (a forged one may name another)
  std::int64_t first_step = 0;
  std::int32_t count = 0;  ///< at least 1
  /// count x dof values each, sample after sample; finite (the transport checks the form).
  const double* q = nullptr;
  const double* vhat = nullptr;
  const double* qdot_r = nullptr;
  /// Real time: the send instant on the run's reference clock (realtime::ReferenceTime; 0: none).
  std::int64_t sent_ns = 0;
};

/// The clock lets the agents step up to `until_step`; in real time it also names the start
/// instant (on the run's reference clock, realtime::ReferenceTime; 0 in lockstep).
struct Grant {
  std::int64_t until_step = 0;
  std::int64_t start_ns = 0;
  /// Not empty: the message was malformed (dropped, the text says why); the rest is unset.
  std::string malformed;
};

/// The clock ends the run: at the horizon, or because of another robot or an interrupt.
struct StopOrder {
  bool horizon = false;
  std::string reason;     ///< the clock's words, quoted and escaped (printable as data)
  std::string malformed;  ///< not empty: the message was malformed (dropped)
};

enum class ProgressStatus { Running, Done, Failed };

/// What the agent tells the clock: the step it completed, how it is, its positions (for the
/// clock's spread monitor) and, in real time, its timing figures.
struct ProgressReport {
  std::int64_t completed_step = 0;
  ProgressStatus status = ProgressStatus::Running;
  std::string message;
  const std::vector<double>* q = nullptr;  ///< empty or null: none yet
  bool realtime = false;                   ///< the figures below are set
  std::int64_t deadline_misses = 0;
  std::int64_t worst_jitter_ns = 0;
  std::int64_t late_samples = 0;
  std::int64_t sent_ns = 0;  ///< the report's send instant on the reference clock
};

/// Called by the transport when something arrived (from its own thread).
class TransportEvents {
 public:
  virtual ~TransportEvents() = default;
  virtual void on_samples(std::size_t in_edge) noexcept = 0;
  virtual void on_grants() noexcept = 0;
};

/// Every call may throw std::exception for a fault of the network (an intruder, a malformed
/// sample message, a failed write), naming the cause: an error::Error whose context is this
/// robot, or any other exception (the agent names the robot before its text, once).
class Transport {
 public:
  virtual ~Transport() = default;

  // ---- Discovery and lifecycle
  /// What still keeps this robot from its neighbours ("no sample reader of robot 2; ..."),
  /// "" once every stream of its edges is matched both ways.
  virtual std::string unmatched() = 0;
  /// Tells the clock this robot exists (`ready` = false) or is ready to compute (true).
  virtual void hello(bool ready) = 0;
  /// From now on calls `events` when samples or grants arrive (grants only if `grants`: in
  /// real time the main thread alone takes the one grant). nullptr: no more calls (returns
  /// once a call in progress is done).
  virtual void listen(TransportEvents* events, bool grants) = 0;

  // ---- Samples
  /// Writes the batch on out-edge `out_edge`; false if that edge's history is full of
  /// unacknowledged samples (nothing written, try again after wait_for_acks).
  virtual bool send(std::size_t out_edge, const SampleBatch& batch) = 0;
  /// Waits at most `limit` for out-edge `out_edge`'s reader to acknowledge what was written.
  virtual void wait_for_acks(std::size_t out_edge, std::chrono::milliseconds limit) = 0;
  /// Hands each message that arrived on in-edge `in_edge` to `each`, in order, and forgets it.
  virtual void take_samples(std::size_t in_edge,
                            const std::function<void(const SampleBatch&)>& each) = 0;
  /// Forgets what arrived on in-edge `in_edge` (a sender still finishing never blocks on us).
  virtual void drop_samples(std::size_t in_edge) = 0;

  // ---- The clock
  virtual void take_grants(const std::function<void(const Grant&)>& each) = 0;
  /// Also checks that every stream this robot reads has only its one genuine writer.
  virtual void take_stops(const std::function<void(const StopOrder&)>& each) = 0;
  /// Whether the clock is there now (once it was, it is until it leaves the network).
  virtual bool clock_present() = 0;
  virtual void report(const ProgressReport& report) = 0;
  /// Waits at most `limit` for the clock to acknowledge the reports written.
  virtual void wait_for_report_delivery(std::chrono::milliseconds limit) = 0;

  // ---- The caller's waits
  /// Returns when wake() was called or a stop arrived since the last return, or after `limit`.
  virtual void wait(std::chrono::milliseconds limit) = 0;
  virtual void wake() = 0;
};

}  // namespace consensus::process
