#include "consensus/process/stepper.hpp"

#include <algorithm>

#include "consensus/process/timing.hpp"
#include "consensus/run/process.hpp"

namespace consensus::process {

namespace {

std::vector<std::int32_t> out_edge_batches(const scenario::Scenario& scenario, int robot) {
  const std::vector<std::int32_t> all = run::sample_batches(scenario);
  std::vector<std::int32_t> mine;
  for (std::size_t e = 0; e < scenario.edges.size(); ++e)
    if (scenario.edges[e].from == robot) mine.push_back(all[e]);
  return mine;
}

}  // namespace

Stepper::Stepper(const scenario::Scenario& scenario, int robot, method::Agent& agent,
                 plant::LinkRobot* link, Transport& transport, const RunSettings& settings)
    : AgentRun(scenario, robot, agent, link, transport, settings, out_edge_batches(scenario, robot),
               false),
      report_every_(std::max<std::int64_t>(1, settings.window / 4)) {}

void Stepper::on_samples(std::size_t in_edge) noexcept { on_input(std::ptrdiff_t(in_edge)); }
void Stepper::on_grants() noexcept { on_input(-1); }

// Nothing may escape into the transport (DDS: the C library): a failure is handed to the main
// thread, which ends the run.
void Stepper::on_input(std::ptrdiff_t in_edge) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  try {
    if (finishing_ || failure_) {
      // Keep draining: a neighbour still finishing must never block on this robot's history.
      if (in_edge >= 0) transport_.drop_samples(std::size_t(in_edge));
      return;
    }
    if (in_edge >= 0)
      take_samples(std::size_t(in_edge));
    else
      take_grants();
    advance();
  } catch (const Stopped& stopped) {
    fail(stopped);
  } catch (const std::exception& e) {
    fail(Stopped::failure_of(e, id()));
  }
}

void Stepper::take_samples(std::size_t in_edge) {
  struct IntoQueues {
    Stepper& self;
    void message(std::int64_t, std::int64_t) {}
    method::Sample& slot() { return self.incoming_; }
    void filled(std::int64_t) { self.agent_.receive(self.incoming_); }
  };
  take_checked_samples(
      in_edge, [] { return std::int64_t(0); }, IntoQueues{*this});
}

// An edge's batch is sent when full, not whenever stepping pauses for an input (in a tightly
// coupled lockstep that is after nearly every step, and it made every batch one sample long).
// That cannot deadlock. Let p be a robot's newest sample index (it computes step p next).
// Robot i, paused computing step p_i, waits over the edge l -> i (delay d, batch b) for sample
// p_i - d + 1 (p_i for d = 0, the zero-order hold). Either l has not computed it, or l holds
// it unsent on that edge among at most b - 1 samples (a full batch is sent at once); both give
// p_l <= p_i - (L + 1 - b), L = max(d, 1). Inside a strongly connected component
// sample_batches chooses b <= L + phi_i - phi_l for a potential phi per robot, so
//   p_l + phi_l <= p_i + phi_i - 1:
// along a chain of robots waiting for each other p + phi descends, and the chain leaves a
// component only upstream, so it cannot close into a cycle (phi = 0, b = L is the plain case:
// p itself descends). It ends at a robot that can step; or at one whose edge's history is
// full (b samples held on that edge), which waits only for acks, given by the reader's
// transport whatever its robot waits for; or at one paused by the grant, which flushes every
// edge below (its downstream readers, and a one-step window, need that). The last sample (the
// horizon) is flushed too. test_sample_batches replays these rules step by step on random graphs.
void Stepper::advance() {
  if (blocked_edge()) {
    for (auto& out : outbound_)
      if (out.blocked) try_flush(out);
    if (blocked_edge()) return;
  }
  if (!initial_sent_) {
    if (granted_ == 0) return;
    publish_sample();  // sample 0: every robot of the run has matched every other
    initial_sent_ = true;
    last_step_ = Clock::now();
    if (!try_flush_all()) return;
  }
  const std::int64_t K = scenario_.steps;
  while (!blocked_edge() && !final_recorded_ && agent_.ready() &&
         (agent_.step_index() == K || agent_.step_index() < granted_)) {
    if (agent_.step_index() == K) {
      csv_.write(agent_.record());
      if (network_trace_) network_trace_->write(K, agent_);
      final_recorded_ = true;
      transport_.wake();  // the main thread finishes the run
    } else {
      const method::AgentRecord& record = agent_.step();
      if (run::is_output_step(scenario_, record.step)) csv_.write(record);
      if (network_trace_) network_trace_->write(record.step, agent_);
      publish_sample();
      const std::int64_t done = agent_.step_index();
      if (done % report_every_ == 0 || done == granted_ || done == K)
        report(ProgressStatus::Running);
    }
    last_step_ = Clock::now();
    if (last_step_ - last_report_ > settings_.timeouts.heartbeat) report(ProgressStatus::Running);
  }
  if (agent_.step_index() >= std::min(granted_, K)) try_flush_all();
}

void Stepper::compute() {
  last_step_ = Clock::now();
  while (true) {
    std::ptrdiff_t blocked = -1;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (failure_) throw *failure_;
      check_stop();
      check_clock();
      take_grants();  // normally the events' job; this keeps a missed call harmless
      for (std::size_t j = 0; j < inbound_.size(); ++j) take_samples(j);
      advance();
      if (final_recorded_) return;
      const auto now = Clock::now();
      if (now - last_report_ > settings_.timeouts.heartbeat) report(ProgressStatus::Running);
      if (now - last_step_ > settings_.timeouts.stall)
        throw Stopped(error::Kind::Failure, id(), stall_reason());
      if (const Outbound* out = blocked_edge()) blocked = out - outbound_.data();
    }
    if (blocked >= 0)  // the receive thread, free of the lock, processes the acks meanwhile
      transport_.wait_for_acks(std::size_t(blocked), timing::kAckWaitSlice);
    else  // the stop and the events' news wake it; the timeout only paces heartbeats and
          // checks (64 agents polling every 20 ms cost 3 000 context switches a second)
      transport_.wait(settings_.timeouts.heartbeat / 2);
  }
}

std::string Stepper::stall_reason() const {
  const std::int64_t k = agent_.step_index();
  std::string reason = "no progress for " + run::seconds_text(settings_.timeouts.stall) +
                       " at step " + std::to_string(k) + ": ";
  if (const Outbound* out = blocked_edge())
    return reason + "out-neighbour robot " + std::to_string(out->receiver) +
           " acknowledges no samples (the writer's history of that edge is full)";
  if (k < scenario_.steps && k >= granted_)
    return reason + "waiting for a grant beyond step " + std::to_string(granted_) +
           (clock_seen() ? "" : " (no clock has appeared)");
  for (int sender : agent_.in_neighbours()) {
    const method::DelayQueue& queue = agent_.queue(sender);
    if (!queue.ready_for(k))
      return reason + "waiting for sample " + std::to_string(queue.newest_needed(k)) +
             " of robot " + std::to_string(sender) + " (newest " + std::to_string(queue.newest()) +
             ")";
  }
  return reason + "waiting";
}

}  // namespace consensus::process
