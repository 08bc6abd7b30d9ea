#include "consensus/process/pacer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "consensus/plant/link_robot.hpp"
#include "consensus/process/timing.hpp"
#include "consensus/run/process.hpp"

namespace consensus::process {

Pacer::Pacer(const scenario::Scenario& scenario, int robot, method::Agent& agent,
             plant::LinkRobot* link, Transport& transport, const RunSettings& settings,
             Timebase& time, realtime::HostGrant host)
    : AgentRun(scenario, robot, agent, link, transport, settings,
               // a sample is sent the moment it exists
               std::vector<std::int32_t>(robot_edges(scenario, robot).receivers.size(), 1), true),
      time_(time),
      host_(std::move(host)),
      inboxes_(inbound_.size()),
      used_latency_(inbound_.size(), run::kNoLatency) {
  agent_.hold_late_samples();  // throws for continuous control, naming it
}

void Pacer::on_samples(std::size_t in_edge) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  try {
    if (finishing_ || failure_) {
      transport_.drop_samples(in_edge);
      return;
    }
    // One arrival stamp and one latency per message: its samples share one write.
    struct IntoInbox {
      const Pacer& pacer;
      Inbox& in;
      std::int64_t latency = run::kNoLatency;
      void message(std::int64_t arrived, std::int64_t sent) {
        latency = sent > 0 ? pacer.one_way_latency_ns(arrived, sent) : run::kNoLatency;
        if (sent > 0) in.latency.add(latency);
      }
      method::Sample& slot() { return in.samples.emplace_back(); }
      void filled(std::int64_t arrived) {
        in.arrived.push_back(arrived);
        in.latency_of.push_back(latency);
      }
    };
    take_checked_samples(
        in_edge, [this] { return time_.now_ns(); }, IntoInbox{*this, inboxes_[in_edge]});
  } catch (const Stopped& stopped) {
    fail(stopped);
  } catch (const std::exception& e) {
    fail(Stopped::failure_of(e, id()));
  }
}

// What arrived by `cutoff` (a cycle's start: its deadline, not the later moment this thread
// woke) goes into the agent's delay queues. So whether a sample is late does not depend on
// which agent the scheduler happened to run first; a zero-delay edge's sample k, sent at the
// sender's cycle k, is late every time.
void Pacer::deliver_inbox(std::int64_t cutoff) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (failure_) throw *failure_;
  for (auto& in : inboxes_) {
    std::size_t n = 0;
    for (; n < in.samples.size() && in.arrived[n] <= cutoff; ++n) {
      agent_.receive(in.samples[n]);
      in.delivered.emplace_back(in.samples[n].step, in.latency_of[n]);
    }
    in.samples.erase(in.samples.begin(), in.samples.begin() + std::ptrdiff_t(n));
    in.arrived.erase(in.arrived.begin(), in.arrived.begin() + std::ptrdiff_t(n));
    in.latency_of.erase(in.latency_of.begin(), in.latency_of.begin() + std::ptrdiff_t(n));
  }
}

// The sample used never goes back (the newest arrived or the one due, docs/method.md §6.3), so
// the samples below it are forgotten. The initial history is made of sample 0.
const std::vector<std::int64_t>& Pacer::used_latencies() {
  const std::vector<std::int64_t>& used = agent_.used_samples();
  for (std::size_t j = 0; j < inboxes_.size(); ++j) {
    auto& delivered = inboxes_[j].delivered;
    const std::int64_t sample = std::max<std::int64_t>(0, used[j]);
    while (!delivered.empty() && delivered.front().first < sample) delivered.pop_front();
    used_latency_[j] = !delivered.empty() && delivered.front().first == sample
                           ? delivered.front().second
                           : run::kNoLatency;
  }
  return used_latency_;
}

// Admission may take a while: a link robot hears from this agent meanwhile. Sample 0 is the
// initial history every neighbour needs before its first cycle.
std::int64_t Pacer::await_start() {
  const auto deadline = Clock::now() + settings_.timeouts.discovery;
  auto last_alive = Clock::now();
  while (start_ns_ == 0) {
    check_stop();
    check_clock();
    take_grants();
    if (start_ns_ != 0) break;
    if (Clock::now() > deadline)
      throw Stopped(error::Kind::Failure, id(),
                    "no start instant from the clock within " +
                        run::seconds_text(settings_.timeouts.discovery));
    if (Clock::now() - last_report_ > settings_.timeouts.heartbeat) report(ProgressStatus::Running);
    if (link_ && Clock::now() - last_alive > timing::kLinkKeepAliveEvery) {
      last_alive = Clock::now();
      const plant::RobotStatus alive = link_->keep_alive();
      if (!alive.ok()) throw method::RobotFailure(id(), link_->describe(), alive.message);
    }
    transport_.wait(timing::kStartPoll);
  }
  publish_sample();  // sample 0
  flush_waiting(settings_.timeouts.stall);
  initial_sent_ = true;
  const std::int64_t poll = std::chrono::nanoseconds(timing::kInitialSamplePoll).count();
  while (time_.now_ns() < start_ns_) {
    deliver_inbox(std::numeric_limits<std::int64_t>::max());
    if (agent_.ready()) break;
    time_.sleep_until_ns(std::min(start_ns_, time_.now_ns() + poll));
  }
  deliver_inbox(std::numeric_limits<std::int64_t>::max());
  if (!agent_.ready()) {
    std::string missing;
    for (int sender : agent_.in_neighbours())
      if (agent_.queue(sender).newest() < 0)
        missing += (missing.empty() ? "" : ", ") + std::to_string(sender);
    throw Stopped(error::Kind::Failure, id(),
                  "no initial sample from robot(s) " + missing + " by the start instant");
  }
  return start_ns_;
}

// The periodic loop. Cycle k: wait for its start (the absolute deadline start + k T on the
// host clock, or State k of a link robot, whose own clock paces it), send sample k, take what
// arrived, compute tau_k. The final cycle K only records the last row.
void Pacer::compute() {
  const std::int64_t K = scenario_.steps;
  const std::int64_t period = std::llround(scenario_.step * 1e9);
  const std::int64_t start = await_start();
  loop_.emplace(period, std::size_t(K + 1));
  auto last_check = Clock::now();
  for (std::int64_t k = 0; k <= K; ++k) {
    std::int64_t begin = start + k * period, wake;
    if (link_ && k > 0) {
      // read at the end of the last cycle, on this host's clock
      begin = wake = time_.from_host_clock(link_->state_arrival_ns());
    } else {
      time_.sleep_until_ns(begin);
      wake = time_.now_ns();
    }
    if (k > 0) publish_sample();  // sample k: q_k is measured now
    deliver_inbox(begin);
    if (k == K) {
      csv_.write(agent_.record());
      if (network_trace_) network_trace_->write(K, agent_, &used_latencies());
      if (link_) link_->deactivate();  // the arm stops now, not at the robot's watchdog
    } else {
      const method::AgentRecord& record = agent_.step();  // a link robot: returns with State k + 1
      if (run::is_output_step(scenario_, record.step)) csv_.write(record);
      if (network_trace_) network_trace_->write(record.step, agent_, &used_latencies());
    }
    loop_->cycle(begin, wake,
                 link_ && k < K ? time_.from_host_clock(link_->command_sent_ns()) : time_.now_ns());
    const auto now = Clock::now();
    if (now - last_check > timing::kRealtimeCheckEvery) {  // not every cycle: checks cost
      last_check = now;
      check_stop();
      check_clock();
      if (now - last_report_ > timing::kRealtimeReportEvery) report(ProgressStatus::Running);
    }
  }
  final_recorded_ = true;
}

void Pacer::add_timing(ProgressReport& r) const {
  if (!loop_) return;
  r.realtime = true;
  r.deadline_misses = loop_->deadline_misses();
  r.worst_jitter_ns = loop_->jitter().max();
  for (std::int64_t late : agent_.late_samples()) r.late_samples += late;
  r.sent_ns = time_.now_ns();
}

std::optional<run::RealtimeReport> Pacer::realtime_report() const {
  run::RealtimeReport r;
  auto figures = [](const realtime::Distribution& d) {
    return run::TimingFigures{double(d.quantile(0.5)) * 1e-9, double(d.quantile(0.99)) * 1e-9,
                              double(d.max()) * 1e-9, std::int64_t(d.count())};
  };
  r.pacing = link_ ? "robot state stream" : "host clock";
  r.host = host_.summary();
  if (const std::optional<realtime::ReferenceTime> reference = time_.reference()) {
    r.on_reference_clock = true;
    r.clock_offset_ns = reference->offset_ns();
    r.clock_uncertainty_ns = reference->uncertainty_ns();
  }
  if (loop_) {
    r.cycles = loop_->cycles();
    r.deadline_misses = loop_->deadline_misses();
    r.jitter = figures(loop_->jitter());
    r.wake_latency = figures(loop_->wake_latency());
  }
  for (std::size_t j = 0; j < inboxes_.size(); ++j) {
    const int sender = agent_.in_neighbours()[j];
    r.edges.push_back(run::RealtimeReport::Edge{sender, agent_.queue(sender).delay_steps(),
                                                agent_.late_samples()[j],
                                                figures(inboxes_[j].latency)});
  }
  return r;
}

}  // namespace consensus::process
