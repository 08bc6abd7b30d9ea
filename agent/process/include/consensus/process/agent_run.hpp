#pragma once
// One robot's run over a Transport, what stepping (lockstep, Stepper) and pacing (real time,
// Pacer) share: the lifecycle (discover, activate, compute, finish), the sample streams of its
// edges, the clock's grants and stop, progress reports, and the run folder's files.
//
// Lifecycle of run(): hello; wait until every stream of the robot's edges is matched; listen
// and say ready; compute to the horizon (the subclass); write the files, send what is pending
// and the final report, wait for the clock's stop; stop listening.
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "consensus/error/error.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/method/agent.hpp"
#include "consensus/process/sample_stream.hpp"
#include "consensus/process/transport.hpp"
#include "consensus/run/connection.hpp"
#include "consensus/run/network_output.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/run/timeouts.hpp"
#include "consensus/run/window.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::plant {
class LinkRobot;
}

namespace consensus::process {

/// Why a run ended early: an Error about this robot (what() names it once, as the context
/// says), its kind the status the process exits with. It stays private to the process
/// library: it only carries a failure from where it is found (a check, the receive thread) to
/// AgentRun::run(), which turns it into the Outcome; no caller outside ever sees one.
struct Stopped : error::Error {
  Stopped(error::Kind kind, error::Context context, std::string detail)
      : error::Error(kind, std::move(detail), std::move(context)) {}
  Stopped(error::Kind kind, int robot, std::string detail)
      : Stopped(kind, error::Context{robot, {}, {}}, std::move(detail)) {}
  /// Any exception as a failure of robot `robot`: an Error about that robot keeps its context
  /// (its words are not said twice), any other names the robot before its text.
  static Stopped failure_of(const std::exception& e, int robot);
};

/// What a run is told from outside its scenario.
struct RunSettings {
  std::string out_dir;      ///< the run folder: robot CSV, network trace, metrics
  std::int64_t window = 1;  ///< the clock's grant window (resolve_window): the report cadence
  run::Timeouts timeouts;
  /// A secure run: the clock may be unmatched briefly (timing::kSecureClockGrace).
  bool secure = false;
  long parent_pid = 0;  ///< the launcher's pid (0: started by hand)
};

/// How the run ended: the process exit code, and the reason of a failure ("" on success),
/// which names the robot exactly once ("robot 2: the clock is gone at step 60 ...").
struct Outcome {
  int exit_code = 0;
  std::string failure;
};

/// The neighbours of robot `robot` in the transport's edge order: out-edge i leads to
/// receivers[i] (the scenario's order of edges), in-edge j comes from senders[j] (ascending,
/// Agent::in_neighbours()).
struct RobotEdges {
  std::vector<int> receivers;
  std::vector<int> senders;
};
RobotEdges robot_edges(const scenario::Scenario& scenario, int robot);

class AgentRun : protected TransportEvents {
 public:
  ~AgentRun() override;
  AgentRun(const AgentRun&) = delete;
  AgentRun& operator=(const AgentRun&) = delete;

  /// The whole run; never throws. A file that could not be written fails the robot (exit 1,
  /// the clock told), whatever the computation did: a run folder is complete or says why not.
  Outcome run();

 protected:
  /// `agent` is robot `robot` of `scenario` (its link robot `link`, or null), whose samples
  /// `transport` carries; out-edge i sends `batches[i]` samples per message.
  AgentRun(const scenario::Scenario& scenario, int robot, method::Agent& agent,
           plant::LinkRobot* link, Transport& transport, const RunSettings& settings,
           std::vector<std::int32_t> batches, bool realtime);

  /// Computes to the horizon (lockstep or real time); throws Stopped or std::exception.
  virtual void compute() = 0;
  /// The real-time figures for the metrics file (none in lockstep). Called by the main thread
  /// once the listeners only drain.
  virtual std::optional<run::RealtimeReport> realtime_report() const { return std::nullopt; }
  /// The moment a message is sent, for the receiver's latency (0: not stamped).
  virtual std::int64_t send_stamp_ns() const { return 0; }
  /// Adds the real-time figures to a report (nothing in lockstep).
  virtual void add_timing(ProgressReport&) const {}

  /// One out-edge's samples held back until its batch is full.
  struct Outbound {
    int receiver = 0;
    std::int32_t batch = 1;          ///< steps per message (1 in real time)
    std::int32_t pending_count = 0;  ///< samples held back, from step pending_first on
    std::int64_t pending_first = 0;
    std::vector<double> pending_q, pending_vhat, pending_qdot_r;
    bool blocked = false;       ///< the last send found the edge's history full
    std::int64_t messages = 0;  ///< sample messages sent (CONSENSUS_TRACE)
  };

  int id() const { return robot_.id; }
  std::string who() const { return "robot " + std::to_string(id()); }
  void trace(const std::string& what) const;

  // ---- Samples (callers hold mutex_ while the listeners run)
  /// Batches sample k_now on every out-edge, sending each full batch.
  void publish_sample();
  /// Sends the edge's pending batch; false if its history is full (the batch stays pending,
  /// the edge is `blocked`).
  bool try_flush(Outbound& out);
  bool try_flush_all();
  const Outbound* blocked_edge() const;
  /// The main thread alone: sends what is pending, waiting for each edge's acks as long as
  /// its history is full, for at most `limit`.
  void flush_waiting(std::chrono::milliseconds limit);

  /// Every message that arrived on in-edge `in_edge`, checked (SampleStream), told to
  /// `into.message(arrived_ns, sent_ns)` and decoded sample by sample into `into.slot()`, each
  /// handed on by `into.filled(arrived_ns)`. The arrival is stamped by `stamp()` (0 when it is
  /// not needed). One path for lockstep and real time, so both check exactly the same things.
  template <class Into, class Stamp>
  void take_checked_samples(std::size_t in_edge, Stamp&& stamp, Into&& into);

  // ---- The clock
  void take_grants();
  /// Throws Stopped for a signal, a stop order of the clock (other than the horizon once it
  /// is reached) or too many malformed control messages.
  void check_stop();
  bool clock_present();
  bool clock_seen() const { return clock_seen_; }
  /// Throws Stopped("the clock is gone at step k") once the clock that was there has left.
  void check_clock();
  void report(ProgressStatus status, const std::string& message = {});
  /// The receive thread's failure, handed to the main thread, which ends the run.
  void fail(Stopped stopped) noexcept;

  const scenario::Scenario& scenario_;
  const method::RobotSetup robot_;
  method::Agent& agent_;
  plant::LinkRobot* link_;  ///< the link robot inside agent_, if any
  Transport& transport_;
  const RunSettings settings_;
  const bool realtime_;
  std::vector<Outbound> outbound_;     ///< the scenario's order of edges
  std::vector<SampleStream> inbound_;  ///< per in-neighbour, ascending
  run::RobotCsvWriter csv_;
  std::unique_ptr<run::NetworkTraceWriter> network_trace_;  ///< output.network_trace

  std::int64_t granted_ = 0;   ///< the clock's grant: steps up to this one may be computed
  std::int64_t start_ns_ = 0;  ///< real time: the clock's start instant (reference clock)
  std::vector<double> last_q_;
  method::Sample incoming_, outgoing_;
  using Clock = std::chrono::steady_clock;
  Clock::time_point last_report_ = Clock::now(), last_step_ = Clock::now();

  std::mutex mutex_;  ///< guards the agent, its files and the flags below while listening
  bool initial_sent_ = false, final_recorded_ = false, finishing_ = false;
  std::optional<Stopped> failure_;  ///< raised in the receive thread, thrown by the main thread
  std::int64_t publish_blocked_count_ = 0;  ///< sends that found a history full

 private:
  void announce(bool ready) { transport_.hello(ready); }
  void discover();
  void activate();
  void deactivate();
  std::string sample_counts();
  void malformed_control(const std::string& what);
  void finish(std::string& failure, int& code);
  void await_horizon_stop();

  static constexpr int kMalformedControlLimit = 3;  ///< malformed control messages end the run
  int malformed_control_ = 0;
  bool clock_seen_ = false;  ///< the clock was there once
  std::optional<Clock::time_point> clock_absent_since_;
};

template <class Into, class Stamp>
void AgentRun::take_checked_samples(std::size_t in_edge, Stamp&& stamp, Into&& into) {
  SampleStream& stream = inbound_[in_edge];
  const Eigen::Index dof = agent_.dof();
  transport_.take_samples(in_edge, [&](const SampleBatch& batch) {
    const std::int64_t arrived = stamp();
    try {
      stream.accept(batch);
    } catch (const MalformedSample& e) {
      throw Stopped(error::Kind::Failure, id(), e.what());
    }
    into.message(arrived, batch.sent_ns);
    for (std::int32_t i = 0; i < batch.count; ++i) {
      const std::size_t at = std::size_t(i) * std::size_t(dof);
      method::Sample& s = into.slot();
      s.robot = batch.robot;
      s.step = batch.first_step + i;
      s.t = double(s.step) * scenario_.step;
      s.q = Eigen::Map<const Eigen::VectorXd>(batch.q + at, dof);
      s.vhat = Eigen::Map<const Eigen::VectorXd>(batch.vhat + at, dof);
      into.filled(arrived);
    }
  });
}

}  // namespace consensus::process
