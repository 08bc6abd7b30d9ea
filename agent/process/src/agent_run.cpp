#include "consensus/process/agent_run.hpp"

#include <algorithm>
#include <filesystem>
#include <thread>

#include "consensus/plant/link_robot.hpp"
#include "consensus/process/timing.hpp"
#include "consensus/run/process.hpp"

namespace consensus::process {

Stopped Stopped::failure_of(const std::exception& e, int robot) {
  if (const auto* error = dynamic_cast<const error::Error*>(&e); error && error->robot() == robot)
    return Stopped(error::Kind::Failure, error->context(), error->detail());
  return Stopped(error::Kind::Failure, robot, e.what());
}

RobotEdges robot_edges(const scenario::Scenario& scenario, int robot) {
  RobotEdges edges;
  for (const auto& edge : scenario.edges) {
    if (edge.from == robot) edges.receivers.push_back(edge.to);
    if (edge.to == robot) edges.senders.push_back(edge.from);
  }
  std::sort(edges.senders.begin(), edges.senders.end());
  return edges;
}

AgentRun::AgentRun(const scenario::Scenario& scenario, int robot, method::Agent& agent,
                   plant::LinkRobot* link, Transport& transport, const RunSettings& settings,
                   std::vector<std::int32_t> batches, bool realtime)
    : scenario_(scenario),
      robot_(scenario::resolve_robot(scenario, robot)),
      agent_(agent),
      link_(link),
      transport_(transport),
      settings_(settings),
      realtime_(realtime),
      csv_((std::filesystem::path(settings.out_dir) / run::robot_csv_name(robot)).string(),
           robot_) {
  // Programming errors, named by the caller (run_agent names the robot of any exception).
  const RobotEdges edges = robot_edges(scenario, robot);
  if (edges.senders != agent_.in_neighbours())
    throw std::logic_error("the agent's in-neighbours are not the scenario's");
  if (batches.size() != edges.receivers.size())
    throw std::logic_error(std::to_string(batches.size()) + " batch sizes for " +
                           std::to_string(edges.receivers.size()) + " out-edges");
  for (std::size_t i = 0; i < edges.receivers.size(); ++i) {
    Outbound out;
    out.receiver = edges.receivers[i];
    out.batch = std::max<std::int32_t>(1, batches[i]);
    outbound_.push_back(std::move(out));
  }
  for (int sender : edges.senders) inbound_.emplace_back(sender, scenario.steps);
  // output.network_trace, or the rows of a network model or of real time for run.mcap
  network_trace_ = run::make_edge_rows_writer(scenario, settings.out_dir, robot_, realtime);
}

AgentRun::~AgentRun() = default;

void AgentRun::trace(const std::string& what) const { run::trace(who() + " " + what); }

Outcome AgentRun::run() {
  trace("constructed");
  std::string failure;
  int code = exit_code::kSuccess;
  try {
    announce(false);
    discover();
    activate();
    compute();
    trace("computed (" + sample_counts() + ")");
  } catch (const Stopped& stopped) {
    failure = stopped.what();
    code = stopped.exit_status();
  } catch (const std::exception& e) {
    failure = Stopped::failure_of(e, id()).what();
    code = exit_code::kFailure;
  }
  finish(failure, code);
  deactivate();
  return Outcome{code, failure};
}

// Volatile sample streams reach only matched readers, and a reader accepts data only from
// writers it has discovered itself. So each agent waits until its writer has matched every
// other robot's reader and its reader every other robot's writer, then says it is ready; the
// clock's first grant (all robots ready) is what allows sample 0 to be written.
void AgentRun::discover() {
  const auto deadline = Clock::now() + settings_.timeouts.discovery;
  for (std::string gap = transport_.unmatched(); !gap.empty(); gap = transport_.unmatched()) {
    check_stop();
    if (Clock::now() > deadline)
      throw Stopped(error::Kind::Failure, id(),
                    "discovery timed out after " + run::seconds_text(settings_.timeouts.discovery) +
                        ": " + gap);
    std::this_thread::sleep_for(timing::kDiscoveryPoll);
  }
}

// From here on inputs are processed where they arrive; then this robot says it is ready. In
// real time the main thread alone waits for the (single) grant: nothing steps on input.
void AgentRun::activate() {
  transport_.listen(this, !realtime_);
  announce(true);
  trace("ready");
}

void AgentRun::deactivate() { transport_.listen(nullptr, false); }

// Each out-edge sends its samples in batches of its own size (sample_batches); everything
// pending is flushed before this agent waits for a grant, so no neighbour waits on it forever.
void AgentRun::publish_sample() {
  agent_.sample_into(outgoing_);
  const method::Sample& s = outgoing_;
  for (auto& out : outbound_) {
    if (out.pending_count == 0) out.pending_first = s.step;
    out.pending_q.insert(out.pending_q.end(), s.q.data(), s.q.data() + s.q.size());
    out.pending_vhat.insert(out.pending_vhat.end(), s.vhat.data(), s.vhat.data() + s.vhat.size());
    out.pending_qdot_r.insert(out.pending_qdot_r.end(), s.qdot_r.data(),
                              s.qdot_r.data() + s.qdot_r.size());
    ++out.pending_count;
    if (out.pending_count >= out.batch) try_flush(out);
  }
  last_q_.assign(s.q.data(), s.q.data() + s.q.size());
}

// A full history makes the send fail at once (the DDS writer never blocks: in the receive
// thread, a wait for acks could never end, that thread processes them); the batch stays
// pending, the edge's `blocked` stops the stepping, and the main thread waits for that edge's
// acks without the lock before the next attempt.
bool AgentRun::try_flush(Outbound& out) {
  if (out.pending_count == 0) return true;
  SampleBatch batch;
  batch.robot = id();
  batch.first_step = out.pending_first;
  batch.count = out.pending_count;
  batch.q = out.pending_q.data();
  batch.vhat = out.pending_vhat.data();
  batch.qdot_r = out.pending_qdot_r.data();
  batch.sent_ns = send_stamp_ns();
  const std::size_t edge = std::size_t(&out - outbound_.data());
  if (!transport_.send(edge, batch)) {
    if (!out.blocked) {
      transport_.wake();
      ++publish_blocked_count_;
    }
    out.blocked = true;
    return false;
  }
  out.blocked = false;
  ++out.messages;
  out.pending_count = 0;
  out.pending_q.clear();
  out.pending_vhat.clear();
  out.pending_qdot_r.clear();
  return true;
}

bool AgentRun::try_flush_all() {
  bool all = true;
  for (auto& out : outbound_) all = try_flush(out) && all;
  return all;
}

const AgentRun::Outbound* AgentRun::blocked_edge() const {
  for (const auto& out : outbound_)
    if (out.blocked) return &out;
  return nullptr;
}

void AgentRun::flush_waiting(std::chrono::milliseconds limit) {
  const auto deadline = Clock::now() + limit;
  for (std::size_t i = 0; i < outbound_.size(); ++i)
    while (!try_flush(outbound_[i])) {
      if (Clock::now() > deadline)
        throw std::runtime_error("out-neighbour robot " + std::to_string(outbound_[i].receiver) +
                                 " acknowledged no samples for " + run::seconds_text(limit));
      transport_.wait_for_acks(i, timing::kAckWaitSlice);
    }
}

// For CONSENSUS_TRACE: how often an edge's history was full, and the messages of each out-edge
// (each has one reader, so a message sent is a message delivered).
std::string AgentRun::sample_counts() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::int64_t messages = 0;
  std::string edges;
  for (const auto& out : outbound_) {
    messages += out.messages;
    edges += (edges.empty() ? "" : ", ") + std::string("to robot ") + std::to_string(out.receiver) +
             " " + std::to_string(out.messages) + " of up to " + std::to_string(out.batch) +
             " steps";
  }
  return "writer history full " + std::to_string(publish_blocked_count_) + " times, " +
         std::to_string(messages) + " sample messages, one reader each" +
         (edges.empty() ? "" : ": " + edges);
}

void AgentRun::report(ProgressStatus status, const std::string& message) {
  ProgressReport r;
  r.completed_step = agent_.step_index();
  r.status = status;
  r.message = message;
  r.q = &last_q_;
  add_timing(r);
  transport_.report(r);
  last_report_ = Clock::now();
}

// A malformed control message is dropped and counted; a few of them end the run, named.
void AgentRun::malformed_control(const std::string& what) {
  if (++malformed_control_ >= kMalformedControlLimit)
    throw Stopped(error::Kind::Failure, id(),
                  std::to_string(malformed_control_) +
                      " malformed messages from the clock, the last: " + what);
  run::log_line("consensus-agent: " + who() + ": dropped: " + what);
}

void AgentRun::take_grants() {
  transport_.take_grants([&](const Grant& g) {
    if (!g.malformed.empty()) {
      malformed_control(g.malformed);
      return;
    }
    if ((g.start_ns != 0) != realtime_)
      throw Stopped(error::Kind::Failure, id(),
                    std::string(realtime_ ? "runs in real time, the clock in lockstep"
                                          : "runs in lockstep, the clock in real time") +
                        " (start both with or both without --realtime)");
    granted_ = std::max<std::int64_t>(granted_, g.until_step);
    start_ns_ = std::max<std::int64_t>(start_ns_, g.start_ns);
  });
}

void AgentRun::fail(Stopped stopped) noexcept {
  failure_ = std::move(stopped);
  try {
    transport_.wake();
  } catch (...) {  // the main thread still sees failure_ within one wait
  }
}

void AgentRun::check_stop() {
  if (run::stop_requested.load())
    throw Stopped(
        error::Kind::Interrupted, id(),
        "interrupted" +
            (run::parent_alive(settings_.parent_pid) ? std::string() : " (the launcher died)"));
  transport_.take_stops([&](const StopOrder& stop) {
    if (!stop.malformed.empty()) {
      malformed_control(stop.malformed);
      return;
    }
    if (stop.horizon && agent_.step_index() >= scenario_.steps) return;
    // The clock's words are data here: quoted, control characters escaped (the transport's).
    throw Stopped(error::Kind::StoppedByOther, id(), "stopped by the clock: " + stop.reason);
  });
}

// The clock, once there, is there until it leaves the network: at its exit, or (DDS) a
// participant lease (run::scaled_lease_duration) after it was killed. A clock that stops a run
// sends its stop first (check_stop comes before this), so losing it otherwise means it died.
bool AgentRun::clock_present() {
  const bool present = transport_.clock_present();
  clock_seen_ = clock_seen_ || present;
  return present;
}

void AgentRun::check_clock() {
  if (clock_present() || !clock_seen_) {
    clock_absent_since_.reset();
    return;
  }
  const auto now = Clock::now();
  if (!clock_absent_since_) clock_absent_since_ = now;
  if (settings_.secure && now - *clock_absent_since_ < timing::kSecureClockGrace) return;
  throw Stopped(error::Kind::Failure, id(),
                "the clock is gone at step " + std::to_string(agent_.step_index()) +
                    " (it left without stopping the run)");
}

void AgentRun::finish(std::string& failure, int& code) {
  {
    // From here on the listener only drains, and this thread alone uses agent and files.
    std::lock_guard<std::mutex> lock(mutex_);
    finishing_ = true;
    // The arm stops now, whatever ended the run (the clock's stop, a neighbour's failure):
    // not only when the robot's watchdog notices the silence, which would be named a fault.
    if (!failure.empty() && link_) link_->deactivate();
  }
  auto written = [&](auto&& write) {
    try {
      write();
    } catch (const std::exception& e) {
      const std::string reason = Stopped::failure_of(e, id()).what();
      run::log_line("consensus-agent: " + reason);
      if (code == exit_code::kSuccess) {
        failure = reason;
        code = exit_code::kFailure;
      }
    }
  };
  written([&] { csv_.close(); });
  written([&] {
    if (network_trace_) network_trace_->close();
    run::write_edge_usage(settings_.out_dir, robot_, agent_.edge_usage());
  });
  const std::string recorded = failure;
  std::optional<run::LinkReport> link;
  if (link_)
    link = run::LinkReport{link_->robot_address().to_string(), link_->counters(),
                           link_->commands_sent(), link_->retransmissions(),
                           link_->guard().warnings()};
  const std::optional<run::RealtimeReport> timing_report = realtime_report();
  written([&] {
    run::write_robot_metrics(settings_.out_dir, robot_, agent_.metrics(), agent_.step_index(),
                             recorded, link ? &*link : nullptr,
                             timing_report ? &*timing_report : nullptr);
  });
  if (!failure.empty()) run::log_line("consensus-agent: " + failure);  // names this robot
  // Orphaned (the launcher died, and with it the run): nobody waits for samples or reports.
  if (!run::parent_alive(settings_.parent_pid)) return;
  try {
    const bool success = code == exit_code::kSuccess;
    flush_waiting(success ? settings_.timeouts.stall : timing::kFailureFlushLimit);
    report(success ? ProgressStatus::Done : ProgressStatus::Failed, failure);
    // Leave only when nobody can still need this robot's samples: after a success, that is
    // when the clock says every robot reached the horizon; after a failure, once the clock
    // has the report.
    trace("reported");
    if (success) {
      await_horizon_stop();
      trace("stop received");
    } else
      transport_.wait_for_report_delivery(timing::kFailureReportDelivery);
  } catch (const std::exception& e) {
    const Stopped late = Stopped::failure_of(e, id());  // this robot named once
    run::log_line("consensus-agent: " + error::context_prefix(late.context()) +
                  "while finishing: " + late.detail());
  }
}

void AgentRun::await_horizon_stop() {
  const auto deadline = Clock::now() + settings_.timeouts.stall;
  bool stopped = false;
  while (!stopped) {
    if (Clock::now() > deadline) {
      run::log_line("consensus-agent: " + who() + ": no stop from the clock within " +
                    run::seconds_text(settings_.timeouts.stall) + " after the horizon");
      return;
    }
    // Keep draining: a neighbour still finishing must never block on this robot's history.
    for (std::size_t j = 0; j < inbound_.size(); ++j) transport_.drop_samples(j);
    try {
      transport_.take_stops([&](const StopOrder& stop) { stopped |= stop.malformed.empty(); });
    } catch (const std::exception& e) {
      run::log_line(std::string("consensus-agent: ") + Stopped::failure_of(e, id()).what());
      return;
    }
    if (!stopped && !clock_present()) {
      run::log_line("consensus-agent: " + who() + ": the clock is gone after the horizon");
      return;
    }
    if (!stopped) transport_.wait(timing::kHorizonStopPoll);
  }
}

}  // namespace consensus::process
