// consensus-agent: one robot as its own process. The method is the core's Agent, unchanged;
// this file only moves its samples over DDS and obeys the clock's grants.
//
// Threads: inputs are processed where they arrive. Listeners on the grants and on each
// in-edge's stream run in Cyclone's receive thread, move the samples into the delay queues
// and step the agent as far as its inputs and the grant allow, publishing as it goes. The main
// thread handles the stop, heartbeats and timeouts (and catches up on anything left over).
// One mutex guards the agent and everything it writes. Waking a thread blocked in a waitset for
// every sample cost more than the step itself on a busy 2-core host.
#include "agent_process.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

#include "consensus/dds/dds.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/method/agent.hpp"
#include "consensus/method/robot_backends.hpp"
#include "consensus/plant/link_robot.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/run/network_output.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/run/window.hpp"
#include "consensus/session/session.hpp"

using consensus::session::make_progress;
using consensus::session::Session;

using consensus::method::Agent;
using consensus::method::AgentRecord;
using consensus::method::ControlMode;
using consensus::method::DelayQueue;
using consensus::method::make_simulated_robot;
using consensus::method::RobotSetup;
using consensus::method::Sample;
using consensus::scenario::resolve_robot;
using consensus::scenario::Scenario;
using consensus::scenario::scenario_hash;

namespace consensus::run {

namespace {

using Clock = std::chrono::steady_clock;
/// How long a secure run's agent waits for a clock that disappeared to be matched again.
constexpr auto kSecureClockGrace = std::chrono::seconds(3);
using namespace std::chrono_literals;
namespace wire = dds::wire;

/// The robot's Agent: continuous, or sampled-data through its backend (a link robot is the
/// robot side at `address`, or at the scenario's hardware.address).
/// In real time a link robot runs on its own clock (LinkRobot::set_free_run).
/// The link key comes over the launcher's pipe (`key_fd`) with the address it gives, or from
/// the scenario's hardware.key_file for a driver started by hand (docs/hardware.md, "Threat
/// model and keys").
Agent make_agent(const RobotSetup& robot, const std::string& address, int key_fd,
                 plant::LinkRobot*& link, bool realtime) {
  if (robot.control.mode == ControlMode::Continuous) return Agent(robot);
  if (robot.hardware.backend != plant::PlantBackend::Link)
    return Agent(robot, make_simulated_robot(robot));
  const std::string where = address.empty() ? robot.hardware.address : address;
  const std::optional<plant::UdpAddress> peer = plant::UdpAddress::parse_endpoint(where);
  if (!peer)
    throw std::invalid_argument("robot " + std::to_string(robot.id) +
                                " has backend link but no robot address (IP:PORT), got '" + where +
                                "'");
  if (key_fd < 0 && robot.hardware.key_file.empty())
    throw std::invalid_argument("robot " + std::to_string(robot.id) +
                                ": no link key for the robot at " + where +
                                " (hardware.key_file, or --link-key-fd from the launcher)");
  const plant::LinkKey key =
      key_fd >= 0 ? plant::read_link_key_fd(key_fd, "--link-key-fd " + std::to_string(key_fd))
                  : plant::read_link_key_file(robot.hardware.key_file);
  auto robot_side = std::make_unique<plant::LinkRobot>(robot.id, robot.dof(), *peer, key,
                                                       robot.hardware.link_timeout);
  robot_side->set_free_run(realtime);
  link = robot_side.get();  // the Agent owns it; the process reads its counters at the end
  return Agent(robot, std::move(robot_side));
}

/// Writes a failure's reason, one line, to the launcher's --report-fd pipe (if any): the run's
/// summary then names this agent's own cause, not how its exit looked from outside.
void tell_launcher(int fd, const std::string& reason) {
  if (fd < 0 || reason.empty()) return;
  std::string line = reason;
  std::replace(line.begin(), line.end(), '\n', ' ');
  line += '\n';
  [[maybe_unused]] const ssize_t written = ::write(fd, line.data(), line.size());
}

/// Why the run ended early: what() is the reason, exit_code what the process returns.
struct Stopped : std::runtime_error {
  Stopped(int code, const std::string& reason) : std::runtime_error(reason), exit_code(code) {}
  int exit_code;
};

class AgentProcess {
 public:
  AgentProcess(const AgentOptions& options, const Scenario& scenario)
      : options_(options),
        scenario_(scenario),
        robot_(resolve_robot(scenario, options.robot)),
        agent_(make_agent(robot_, options.robot_address, options.link_key_fd, link_,
                          options.realtime)),
        window_(resolve_window(scenario, options.window)),
        session_(options.connection, resolve_run_id(options.connection, scenario)),
        peers_(session_.participant),
        sample_qos_(dds::qos::sample_stream_lossless(sample_history_limit(scenario, window_))),
        sample_writer_qos_(dds::qos::sample_stream_lossless_writer()),
        control_qos_(dds::qos::control()),
        hello_writer_(session_.participant, session_.hello,
                      Session::robot_control_writer_qos(options.robot)),
        progress_writer_(session_.participant, session_.progress,
                         Session::robot_control_writer_qos(options.robot)),
        grant_reader_(session_.participant, session_.grant, control_qos_),
        stop_reader_(session_.participant, session_.stop, control_qos_),
        stop_ready_(stop_reader_),
        wake_(session_.participant),
        waitset_(session_.participant),
        csv_((std::filesystem::path(options.out_dir) / robot_csv_name(options.robot)).string(),
             robot_) {
    waitset_.attach(stop_ready_, 2);
    waitset_.attach(wake_, 3);
    for (int sender : agent_.in_neighbours())
      inbound_.push_back(std::make_unique<Inbound>(session_, sender, id(), sample_qos_, peers_));
    if (options.realtime) agent_.hold_late_samples();  // throws for continuous control, naming it
    if (scenario.output.network_trace && !robot_.in_edges.empty())
      network_trace_ = std::make_unique<NetworkTraceWriter>(
          (std::filesystem::path(options.out_dir) / robot_network_trace_name(options.robot))
              .string(),
          robot_);
    const std::vector<std::int32_t> batches = sample_batches(scenario);
    for (std::size_t e = 0; e < scenario.edges.size(); ++e)
      if (scenario.edges[e].from == id())
        outbound_.push_back(std::make_unique<Outbound>(
            session_, id(), scenario.edges[e].to,
            options.realtime ? 1  // a sample is sent the moment it exists
                             : batches[e],
            sample_writer_qos_));
    report_every_ = std::max<std::int64_t>(1, window_ / 4);
  }

  // Lifecycle: the constructor configures (entities, CSV); run() then discovers the
  // neighbours, activates (listeners, ready), computes to the horizon, finishes (files, final
  // report, the clock's stop) and deactivates (listeners gone).
  int run() {
    trace("constructed");
    std::string failure;
    int code = exit_code::kSuccess;
    try {
      announce(false);
      discover();
      activate();
      if (options_.realtime)
        compute_realtime();
      else
        compute();
      trace("computed (" + sample_counts() + ")");
    } catch (const Stopped& stopped) {
      failure = stopped.what();
      code = stopped.exit_code;
    } catch (const std::exception& e) {
      failure = e.what();
      code = exit_code::kFailure;
    }
    finish(failure, code);
    deactivate();
    tell_launcher(options_.report_fd,
                  failure.rfind(who() + ":", 0) == 0 || failure.rfind(who() + " ", 0) == 0
                      ? failure
                      : who() + ": " + failure);
    return code;
  }

 private:
  struct Inbound;   // one in-edge's sample stream, defined below
  struct Outbound;  // one out-edge's sample stream, defined below
  int id() const { return options_.robot; }
  void trace(const std::string& what) const { run::trace(who() + " " + what); }
  std::string who() const { return "robot " + std::to_string(id()); }

  void announce(bool ready) {
    const std::string hash = scenario_hash(scenario_);
    wire::Hello hello{};
    hello.robot = id();
    hello.protocol_version = wire::kProtocolVersion;
    hello.run_id = session_.run_id;
    hello.dof = agent_.dof();
    hello.scenario_hash = wire::borrow(hash);
    hello.ready = ready;
    hello_writer_.write(hello);
  }

  // Volatile sample streams reach only matched readers, and a reader accepts data only from
  // writers it has discovered itself. So each agent waits until its writer has matched every
  // other robot's reader and its reader every other robot's writer, then says it is ready; the
  // clock's first grant (all robots ready) is what allows sample 0 to be written.
  void discover() {
    const auto deadline = Clock::now() + options_.timeouts.discovery;
    auto missing = [&] {
      std::string text;
      for (const auto& out : outbound_)
        if (dds::publication_matched(out->writer).current_count < 1)
          text += std::string(text.empty() ? "" : "; ") + "no sample reader of robot " +
                  std::to_string(out->receiver);
      for (const auto& in : inbound_)
        if (!trusted([&] { return in->writer.check(in->reader); }))
          text += std::string(text.empty() ? "" : "; ") + "no sample writer of robot " +
                  std::to_string(in->sender);
      return text;
    };
    for (std::string gap = missing(); !gap.empty(); gap = missing()) {
      check_stop();
      if (Clock::now() > deadline)
        throw Stopped{exit_code::kFailure, who() + ": discovery timed out after " +
                                               seconds_text(options_.timeouts.discovery) + ": " +
                                               gap};
      std::this_thread::sleep_for(2ms);
    }
  }

  // From here on inputs are processed where they arrive; then this robot says it is ready.
  void activate() {
    for (auto& in : inbound_)
      in->listener =
          std::make_unique<dds::DataAvailableListener>(in->reader, [this, from = in.get()] {
            if (options_.realtime)
              on_sample_realtime(*from);
            else
              on_input(from);
          });
    // In real time the main thread alone waits for the (single) grant: nothing steps on input.
    if (!options_.realtime)
      grant_listener_ = std::make_unique<dds::DataAvailableListener>(grant_reader_,
                                                                     [this] { on_input(nullptr); });
    announce(true);
    trace("ready");
  }

  void deactivate() {
    grant_listener_.reset();  // each waits for a call in progress
    for (auto& in : inbound_) in->listener.reset();
  }

  // Each out-edge sends its samples in batches of its own size (sample_batches); everything
  // pending is flushed before this agent waits for a grant, so no neighbour waits on it forever.
  void publish_sample() {
    agent_.sample_into(outgoing_);
    const Sample& s = outgoing_;
    for (auto& out : outbound_) {
      if (out->pending_count == 0) out->pending_first = s.step;
      out->pending_q.insert(out->pending_q.end(), s.q.data(), s.q.data() + s.q.size());
      out->pending_vhat.insert(out->pending_vhat.end(), s.vhat.data(),
                               s.vhat.data() + s.vhat.size());
      out->pending_qdot_r.insert(out->pending_qdot_r.end(), s.qdot_r.data(),
                                 s.qdot_r.data() + s.qdot_r.size());
      ++out->pending_count;
      if (out->pending_count >= out->batch) try_flush(*out);
    }
    last_q_.assign(s.q.data(), s.q.data() + s.q.size());
  }

  // Sends the edge's pending batch; false if its writer's history is full of unacknowledged
  // samples. The write then fails at once (the writer profile never blocks: in the receive
  // thread, a wait for acks could never end, that thread processes them), the batch stays
  // pending, the edge's `blocked` stops the stepping, and the main thread waits for that
  // writer's acks without the lock before the next attempt.
  bool try_flush(Outbound& out) {
    if (out.pending_count == 0) return true;
    wire::AgentSample message = wire::make_agent_sample(
        session_.run_id, id(), out.pending_first, double(out.pending_first) * scenario_.step,
        out.pending_q.data(), out.pending_vhat.data(), out.pending_qdot_r.data(),
        std::size_t(agent_.dof()), out.pending_count);
    if (options_.realtime) message.sent_ns = realtime::monotonic_ns();
    try {
      out.writer.write(message);
    } catch (const dds::Error& e) {
      if (e.code() != dds::retcode::kTimeout) throw;
      if (!out.blocked) {
        wake_.set();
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

  // Every edge's pending batch; false if some writer's history is full.
  bool try_flush_all() {
    bool all = true;
    for (auto& out : outbound_) all = try_flush(*out) && all;
    return all;
  }

  // The out-edge whose last write found its writer's history full, if any.
  Outbound* blocked_edge() const {
    for (const auto& out : outbound_)
      if (out->blocked) return out.get();
    return nullptr;
  }

  // Main thread, when only it uses the writers (finishing): sends what is pending, waiting for
  // each edge's acks as long as its history is full.
  void flush_waiting(std::chrono::milliseconds limit) {
    const auto deadline = Clock::now() + limit;
    for (auto& out : outbound_)
      while (!try_flush(*out)) {
        if (Clock::now() > deadline)
          throw std::runtime_error("out-neighbour robot " + std::to_string(out->receiver) +
                                   " acknowledged no samples for " + seconds_text(limit));
        dds::wait_for_acks(out->writer, 20ms);
      }
  }

  // For CONSENSUS_TRACE: how often a writer's history was full, and the messages of each
  // out-edge (each has one reader, so a message written is a message delivered).
  std::string sample_counts() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::int64_t messages = 0;
    std::string edges;
    for (const auto& out : outbound_) {
      messages += out->messages;
      edges += (edges.empty() ? "" : ", ") + std::string("to robot ") +
               std::to_string(out->receiver) + " " + std::to_string(out->messages) + " of up to " +
               std::to_string(out->batch) + " steps";
    }
    return "writer history full " + std::to_string(publish_blocked_count_) + " times, " +
           std::to_string(messages) + " sample messages, one reader each" +
           (edges.empty() ? "" : ": " + edges);
  }

  void report(std::int32_t status, const std::string& message = {}) {
    wire::Progress p =
        make_progress(session_.run_id, id(), agent_.step_index(), status, message, last_q_);
    if (loop_) {
      p.deadline_misses = loop_->deadline_misses();
      p.worst_jitter_ns = loop_->jitter().max();
      for (std::int64_t late : agent_.late_samples()) p.late_samples += late;
      p.sent_ns = realtime::monotonic_ns();
    }
    progress_writer_.write(p);
    last_report_ = Clock::now();
  }

  // Runs `check` (a SoleWriter check, which pins the first writer matched); an intruder ends
  // the run, named, with this robot's name in front.
  template <class Check>
  bool trusted(Check&& check) {
    try {
      return check();
    } catch (const dds::Intruder& e) {
      throw Stopped{exit_code::kFailure, who() + ": " + e.what()};
    }
  }

  // Every writer this agent reads from is the one it matched first: its in-neighbours' sample
  // writers and the clock's grant and stop writers. Called by the main thread's loops.
  void check_writers() {
    for (auto& in : inbound_) trusted([&] { return in->writer.check(in->reader); });
    trusted([&] { return clock_grants_.check(grant_reader_); });
    trusted([&] { return clock_stops_.check(stop_reader_); });
  }

  // A malformed control message is dropped and counted; a few of them end the run, named.
  void malformed_control(const wire::Malformed& e) {
    if (++malformed_control_ >= kMalformedControlLimit)
      throw Stopped{exit_code::kFailure,
                    who() + ": " + std::to_string(malformed_control_) +
                        " malformed messages from the clock, the last: " + e.what()};
    log_line("consensus-agent: " + who() + ": dropped: " + e.what());
  }

  // Moves everything that arrived into the agent's delay queues. Callers hold mutex_.
  void take_samples() {
    for (auto& in : inbound_) take_samples(*in);
  }

  // Each message is checked in full before use (wire::check_agent_sample). A bad one cannot
  // just be dropped, the stream would lose a sample: it ends the run, naming what was wrong.
  // Every sample of every message, in order, is decoded into `into.slot()` and handed on by
  // `into.filled(arrived_ns)`; the arrival stamp is read only when `stamp_arrival` (real time:
  // latency and lateness). One path, so lockstep and real time check exactly the same things.
  template <typename Into>
  void take_checked_samples(Inbound& in, bool stamp_arrival, Into&& into) {
    const std::size_t dof = std::size_t(agent_.dof());
    in.reader.take([&](const wire::AgentSample& m, const dds::SampleInfo& info) {
      const std::int64_t arrived = stamp_arrival ? realtime::monotonic_ns() : 0;
      trusted([&] {
        in.writer.check(in.reader, info);
        return true;
      });
      const wire::SampleExpectation expected{session_.run_id, in.sender, dof, in.next_step,
                                             scenario_.steps};
      try {
        wire::check_agent_sample(m, expected);
      } catch (const wire::Malformed& e) {
        throw Stopped{exit_code::kFailure, who() + ": " + e.what()};
      }
      in.next_step = m.step + m.count;
      if (stamp_arrival && m.sent_ns > 0) in.latency.add(arrived - m.sent_ns);
      wire::for_each_sample(m, expected, [&](const wire::SampleView& sample) {
        Sample& s = into.slot();
        s.robot = m.robot;
        s.step = sample.step;
        s.t = double(s.step) * scenario_.step;
        s.q = Eigen::Map<const Eigen::VectorXd>(sample.q, Eigen::Index(dof));
        s.vhat = Eigen::Map<const Eigen::VectorXd>(sample.vhat, Eigen::Index(dof));
        into.filled(arrived);
      });
    });
  }

  void take_samples(Inbound& in) {
    struct IntoQueues {
      AgentProcess& self;
      Sample& slot() { return self.incoming_; }
      void filled(std::int64_t) { self.agent_.receive(self.incoming_); }
    };
    take_checked_samples(in, false, IntoQueues{*this});
  }

  void take_grants() {
    grant_reader_.take([&](const wire::Grant& g, const dds::SampleInfo& info) {
      trusted([&] {
        clock_grants_.check(grant_reader_, info);
        return true;
      });
      try {
        wire::check_grant(g, session_.run_id, scenario_.steps);
      } catch (const wire::Malformed& e) {
        malformed_control(e);
        return;
      }
      if ((g.start_ns != 0) != options_.realtime)
        throw Stopped{exit_code::kFailure,
                      who() +
                          (options_.realtime ? ": runs in real time, the clock in lockstep"
                                             : ": runs in lockstep, the clock in real time") +
                          " (start both with or both without --realtime)"};
      granted_ = std::max<std::int64_t>(granted_, g.until_step);
      start_ns_ = std::max<std::int64_t>(start_ns_, g.start_ns);
    });
  }

  // The listeners of the grants (from == nullptr) and of each sample stream, in Cyclone's
  // receive thread; each takes only from its own reader. Nothing may escape into the C
  // library: a failure is handed to the main thread, which ends the run.
  void on_input(Inbound* from) noexcept {
    std::lock_guard<std::mutex> lock(mutex_);
    try {
      if (finishing_ || failure_) {
        // Keep draining: a neighbour still finishing must never block on this robot's history.
        if (from) from->reader.take([](const wire::AgentSample&) {});
        return;
      }
      if (from)
        take_samples(*from);
      else
        take_grants();
      advance();
    } catch (const Stopped& stopped) {
      fail(stopped);
    } catch (const std::exception& e) {
      fail(Stopped{exit_code::kFailure, e.what()});
    }
  }

  void fail(Stopped stopped) noexcept {
    failure_ = std::move(stopped);
    try {
      wake_.set();
    } catch (...) {  // the main thread still sees failure_ within one wait
    }
  }

  void check_stop() {
    if (stop_requested.load())
      throw Stopped{
          exit_code::kInterrupted,
          who() + ": interrupted" +
              (parent_alive(options_.parent_pid) ? std::string() : " (the launcher died)")};
    check_writers();
    stop_reader_.take([&](const wire::Stop& stop, const dds::SampleInfo& info) {
      trusted([&] {
        clock_stops_.check(stop_reader_, info);
        return true;
      });
      try {
        wire::check_stop(stop, session_.run_id);
      } catch (const wire::Malformed& e) {
        malformed_control(e);
        return;
      }
      if (stop.reason == wire::kStopHorizon && agent_.step_index() >= scenario_.steps) return;
      // The clock's words are data here: quoted, control characters escaped.
      throw Stopped{exit_code::kStoppedByOther,
                    who() + ": stopped by the clock: " + wire::quoted(stop.reason_text)};
    });
  }

  // The clock's grant writer, once matched, is matched until the clock leaves DDS: at its exit,
  // or a participant lease (1 s) after it was killed. A clock that stops a run sends its stop
  // first (check_stop comes before this), so losing it otherwise means it died.
  bool clock_present() {
    const bool present = dds::subscription_matched(grant_reader_).current_count > 0;
    clock_seen_ = clock_seen_ || present;
    return present;
  }

  void check_clock() {
    if (clock_present() || !clock_seen_) {
      clock_absent_since_.reset();
      return;
    }
    // In a secure run Cyclone may drop a peer's endpoints and match them again when it redoes
    // an authentication handshake (seen on a starved host): a clock missing for less than
    // kSecureClockGrace is that, not a dead clock. Grants are transient-local, so nothing of
    // the clock is lost meanwhile. Plain runs keep the immediate verdict.
    const auto now = Clock::now();
    if (!clock_absent_since_) clock_absent_since_ = now;
    if (session_.security && now - *clock_absent_since_ < kSecureClockGrace) return;
    throw Stopped{exit_code::kFailure, who() + ": the clock is gone at step " +
                                           std::to_string(agent_.step_index()) +
                                           " (it left DDS without stopping the run)"};
  }

  // Steps while inputs and grant allow. Callers hold mutex_.
  //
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
  // p itself descends). It ends at a robot that can step; or at one whose writer's history is
  // full (b samples held on that edge), which waits only for acks, given by the reader's
  // listener whatever its robot waits for; or at one paused by the grant, which flushes every
  // edge below (its downstream readers, and a one-step window, need that). The last sample (the
  // horizon) is flushed too. test_sample_batches replays these rules step by step on random graphs.
  void advance() {
    if (blocked_edge()) {
      for (auto& out : outbound_)
        if (out->blocked) try_flush(*out);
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
        wake_.set();  // the main thread finishes the run
      } else {
        const AgentRecord& record = agent_.step();
        if (is_output_step(scenario_, record.step)) csv_.write(record);
        if (network_trace_) network_trace_->write(record.step, agent_);
        publish_sample();
        const std::int64_t done = agent_.step_index();
        if (done % report_every_ == 0 || done == granted_ || done == K)
          report(wire::kProgressRunning);
      }
      last_step_ = Clock::now();
      if (last_step_ - last_report_ > options_.timeouts.heartbeat) report(wire::kProgressRunning);
    }
    if (agent_.step_index() >= std::min(granted_, K)) try_flush_all();
  }

  void compute() {
    std::vector<std::intptr_t> triggered;
    last_step_ = Clock::now();
    while (true) {
      Outbound* blocked = nullptr;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (failure_) throw *failure_;
        check_stop();
        check_clock();
        take_grants();  // normally the listeners' job; this keeps a missed call harmless
        take_samples();
        advance();
        if (final_recorded_) return;
        const auto now = Clock::now();
        if (now - last_report_ > options_.timeouts.heartbeat) report(wire::kProgressRunning);
        if (now - last_step_ > options_.timeouts.stall)
          throw Stopped{exit_code::kFailure, stall_reason()};
        blocked = blocked_edge();
      }
      if (blocked)  // the receive thread, free of the lock, processes the acks meanwhile
        dds::wait_for_acks(blocked->writer, 20ms);
      else  // the stop and the listener's news wake it; the timeout only paces heartbeats and
            // checks (64 agents polling every 20 ms cost 3 000 context switches a second)
        waitset_.wait(options_.timeouts.heartbeat / 2, triggered);
      wake_.take();
    }
  }

  // ---- Real time (docs/hardware.md, "Real-time mode") ----
  //
  // The receive thread only moves arrived samples into each stream's inbox, stamped; the main
  // thread runs the periodic loop and alone touches the agent. At the start of cycle k it hands
  // the inbox to the agent: a sample k - n that is not there by then is late (Agent holds the
  // newest earlier one), so what a cycle computes depends only on what arrived before it began.

  void on_sample_realtime(Inbound& in) noexcept {
    std::lock_guard<std::mutex> lock(mutex_);
    try {
      if (finishing_ || failure_) {
        in.reader.take([](const wire::AgentSample&) {});
        return;
      }
      struct IntoInbox {
        Inbound& in;
        Sample& slot() { return in.inbox.emplace_back(); }
        void filled(std::int64_t arrived) { in.inbox_arrived.push_back(arrived); }
      };
      take_checked_samples(in, true, IntoInbox{in});
    } catch (const Stopped& stopped) {
      fail(stopped);
    } catch (const std::exception& e) {
      fail(Stopped{exit_code::kFailure, e.what()});
    }
  }

  // Main thread: what arrived by `cutoff` (a cycle's start: its deadline, not the later
  // moment this thread woke) goes into the agent's delay queues. So whether a sample is late
  // does not depend on which agent the scheduler happened to run first; a zero-delay edge's
  // sample k, sent at the sender's cycle k, is late every time.
  void deliver_inbox(std::int64_t cutoff = std::numeric_limits<std::int64_t>::max()) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (failure_) throw *failure_;
    for (auto& in : inbound_) {
      std::size_t n = 0;
      while (n < in->inbox.size() && in->inbox_arrived[n] <= cutoff) agent_.receive(in->inbox[n++]);
      in->inbox.erase(in->inbox.begin(), in->inbox.begin() + std::ptrdiff_t(n));
      in->inbox_arrived.erase(in->inbox_arrived.begin(),
                              in->inbox_arrived.begin() + std::ptrdiff_t(n));
    }
  }

  // Waits for the clock's start instant (admission may take a while: a link robot hears from
  // this agent meanwhile), publishes sample 0 (the initial history every neighbour needs
  // before its first cycle) and waits, up to the start instant, for the neighbours' ones.
  std::int64_t await_start() {
    const auto deadline = Clock::now() + options_.timeouts.discovery;
    auto last_alive = Clock::now();
    while (start_ns_ == 0) {
      check_stop();
      check_clock();
      take_grants();
      if (start_ns_ != 0) break;
      if (Clock::now() > deadline)
        throw Stopped{exit_code::kFailure, who() + ": no start instant from the clock within " +
                                               seconds_text(options_.timeouts.discovery)};
      if (Clock::now() - last_report_ > options_.timeouts.heartbeat) report(wire::kProgressRunning);
      if (link_ && Clock::now() - last_alive > 100ms) {
        last_alive = Clock::now();
        const plant::RobotStatus alive = link_->keep_alive();
        if (!alive.ok()) throw method::RobotFailure(id(), link_->describe(), alive.message);
      }
      waitset_.wait(5ms);
      wake_.take();
    }
    publish_sample();  // sample 0
    flush_waiting(options_.timeouts.stall);
    initial_sent_ = true;
    while (realtime::monotonic_ns() < start_ns_) {
      deliver_inbox();
      if (agent_.ready()) break;
      std::this_thread::sleep_for(1ms);
    }
    deliver_inbox();
    if (!agent_.ready()) {
      std::string missing;
      for (int sender : agent_.in_neighbours())
        if (agent_.queue(sender).newest() < 0)
          missing += (missing.empty() ? "" : ", ") + std::to_string(sender);
      throw Stopped{exit_code::kFailure, who() + ": no initial sample from robot(s) " + missing +
                                             " by the start instant"};
    }
    return start_ns_;
  }

  // The periodic loop. Cycle k: wait for its start (the absolute deadline start + k T on the
  // host clock, or State k of a link robot, whose own clock paces it), send sample k, take
  // what arrived, compute tau_k. The final cycle K only records the last row.
  void compute_realtime() {
    using realtime::monotonic_ns;
    const std::int64_t K = scenario_.steps;
    const std::int64_t period = std::llround(scenario_.step * 1e9);
    const std::int64_t start = await_start();
    loop_.emplace(period, std::size_t(K + 1));
    auto last_check = Clock::now();
    for (std::int64_t k = 0; k <= K; ++k) {
      std::int64_t begin = start + k * period, wake;
      if (link_ && k > 0) {
        begin = wake = link_->state_arrival_ns();  // read at the end of the last cycle
      } else {
        realtime::sleep_until_ns(begin);
        wake = monotonic_ns();
      }
      if (k > 0) publish_sample();  // sample k: q_k is measured now
      deliver_inbox(begin);
      if (k == K) {
        csv_.write(agent_.record());
        if (network_trace_) network_trace_->write(K, agent_);
        if (link_) link_->deactivate();  // the arm stops now, not at the robot's watchdog
      } else {
        const AgentRecord& record = agent_.step();  // a link robot: returns with State k + 1
        if (is_output_step(scenario_, record.step)) csv_.write(record);
        if (network_trace_) network_trace_->write(record.step, agent_);
      }
      loop_->cycle(begin, wake, link_ && k < K ? link_->command_sent_ns() : monotonic_ns());
      const auto now = Clock::now();
      if (now - last_check > 20ms) {  // the checks cost tens of us: not every cycle
        last_check = now;
        check_stop();
        check_clock();
        if (now - last_report_ > 100ms) report(wire::kProgressRunning);
      }
    }
    final_recorded_ = true;
  }

  RealtimeReport realtime_report() const {
    RealtimeReport r;
    auto figures = [](const realtime::Distribution& d) {
      return TimingFigures{double(d.quantile(0.5)) * 1e-9, double(d.quantile(0.99)) * 1e-9,
                           double(d.max()) * 1e-9, std::int64_t(d.count())};
    };
    r.pacing = link_ ? "robot state stream" : "host clock";
    r.host = host_.summary();
    if (loop_) {
      r.cycles = loop_->cycles();
      r.deadline_misses = loop_->deadline_misses();
      r.jitter = figures(loop_->jitter());
      r.wake_latency = figures(loop_->wake_latency());
    }
    for (std::size_t j = 0; j < inbound_.size(); ++j) {
      const int sender = agent_.in_neighbours()[j];
      r.edges.push_back(RealtimeReport::Edge{sender, agent_.queue(sender).delay_steps(),
                                             agent_.late_samples()[j],
                                             figures(inbound_[j]->latency)});
    }
    return r;
  }

  std::string stall_reason() const {
    const std::int64_t k = agent_.step_index();
    std::string reason = who() + ": no progress for " + seconds_text(options_.timeouts.stall) +
                         " at step " + std::to_string(k) + ": ";
    if (const Outbound* out = blocked_edge())
      return reason + "out-neighbour robot " + std::to_string(out->receiver) +
             " acknowledges no samples (the writer's history of that edge is full)";
    if (k < scenario_.steps && k >= granted_)
      return reason + "waiting for a grant beyond step " + std::to_string(granted_) +
             (clock_seen_ ? "" : " (no clock has appeared)");
    for (int sender : agent_.in_neighbours()) {
      const DelayQueue& queue = agent_.queue(sender);
      if (!queue.ready_for(k))
        return reason + "waiting for sample " + std::to_string(queue.newest_needed(k)) +
               " of robot " + std::to_string(sender) + " (newest " +
               std::to_string(queue.newest()) + ")";
    }
    return reason + "waiting";
  }

  // A file that could not be written fails the robot (exit 1, the clock told), whatever the
  // computation did: a run folder is complete or says why not.
  void finish(std::string& failure, int& code) {
    {
      // From here on the listener only drains, and this thread alone uses agent and writers.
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
        log_line(std::string("consensus-agent: ") + who() + ": " + e.what());
        if (code == exit_code::kSuccess) {
          failure = who() + ": " + e.what();
          code = exit_code::kFailure;
        }
      }
    };
    written([&] { csv_.close(); });
    written([&] {
      if (network_trace_) network_trace_->close();
      write_edge_usage(options_.out_dir, robot_, agent_.edge_usage());
    });
    const std::string recorded = failure;
    std::optional<LinkReport> link;
    if (link_)
      link =
          LinkReport{link_->robot_address().to_string(), link_->counters(), link_->commands_sent(),
                     link_->retransmissions(), link_->guard().warnings()};
    std::optional<RealtimeReport> realtime;
    if (options_.realtime) realtime = realtime_report();  // the listener only drains by now
    written([&] {
      write_robot_metrics(options_.out_dir, robot_, agent_.metrics(), agent_.step_index(), recorded,
                          link ? &*link : nullptr, realtime ? &*realtime : nullptr);
    });
    if (!failure.empty())
      log_line("consensus-agent: " + (failure.rfind(who() + ":", 0) == 0 ? "" : who() + ": ") +
               failure);
    // Orphaned (the launcher died, and with it the run): nobody waits for samples or reports.
    if (!parent_alive(options_.parent_pid)) return;
    try {
      flush_waiting(code == exit_code::kSuccess ? options_.timeouts.stall
                                                : std::chrono::milliseconds(2000));
      report(code == exit_code::kSuccess ? wire::kProgressDone : wire::kProgressFailed, failure);
      // Leave only when nobody can still need this robot's samples: after a success, that is
      // when the clock says every robot reached the horizon; after a failure, once the clock
      // has the report.
      trace("reported");
      if (code == exit_code::kSuccess) {
        await_horizon_stop();
        trace("stop received");
      } else
        dds::wait_for_acks(progress_writer_, 2s);
    } catch (const std::exception& e) {
      log_line(std::string("consensus-agent: ") + who() + ": while finishing: " + e.what());
    }
  }

  void await_horizon_stop() {
    const auto deadline = Clock::now() + options_.timeouts.stall;
    bool stopped = false;
    while (!stopped) {
      if (Clock::now() > deadline) {
        log_line("consensus-agent: " + who() + ": no stop from the clock within " +
                 seconds_text(options_.timeouts.stall) + " after the horizon");
        return;
      }
      // Keep draining: a neighbour still finishing must never block on this robot's history.
      for (auto& in : inbound_) in->reader.take([](const wire::AgentSample&) {});
      try {
        clock_stops_.check(stop_reader_);
      } catch (const dds::Intruder& e) {
        log_line("consensus-agent: " + who() + ": " + e.what());
        return;
      }
      stop_reader_.take([&](const wire::Stop& stop, const dds::SampleInfo& info) {
        if (info.publication_handle != clock_stops_.pinned_handle()) return;
        stopped |= stop.run_id == session_.run_id;
      });
      if (!stopped && !clock_present()) {
        log_line("consensus-agent: " + who() + ": the clock is gone after the horizon");
        return;
      }
      if (!stopped) waitset_.wait(20ms);
    }
  }

  /// The sample stream of one in-edge `from` -> this robot.
  struct Inbound {
    Inbound(Session& session, int from, int self, const dds::Qos& qos,
            const dds::PeerDirectory& peers)
        : sender(from),
          topic(session.participant, dds::wire::sample_topic_name(from, self)),
          reader(session.participant, topic, qos),
          writer("robot " + std::to_string(from), peers) {}
    int sender;
    dds::Topic<wire::AgentSample> topic;
    dds::Reader<wire::AgentSample> reader;
    dds::SoleWriter writer;      ///< the writer matched at discovery, the only one accepted
    std::int64_t next_step = 0;  ///< the step its next message must start at
    std::unique_ptr<dds::DataAvailableListener> listener;  ///< set once discovery is done
    std::vector<Sample> inbox;                ///< real time: arrived, not yet given to the agent
    std::vector<std::int64_t> inbox_arrived;  ///< real time: when each of them arrived [ns]
    realtime::Distribution latency;           ///< real time: one-way latency of its messages [ns]
  };

  /// The sample stream of one out-edge this robot -> `to`: its writer (one reader, robot `to`)
  /// and the samples it still holds back.
  struct Outbound {
    Outbound(Session& session, int self, int to, std::int32_t steps, const dds::Qos& qos)
        : receiver(to),
          batch(steps),
          topic(session.participant, dds::wire::sample_topic_name(self, to)),
          writer(session.participant, topic, qos) {}
    int receiver;
    std::int32_t batch;  ///< steps per message (sample_batch; 1 in real time)
    dds::Topic<wire::AgentSample> topic;
    dds::Writer<wire::AgentSample> writer;
    std::int32_t pending_count = 0;  ///< samples held back, from step pending_first on
    std::int64_t pending_first = 0;
    std::vector<double> pending_q, pending_vhat, pending_qdot_r;
    bool blocked = false;       ///< the last write found the writer's history full
    std::int64_t messages = 0;  ///< sample messages written (CONSENSUS_TRACE)
  };

  const AgentOptions& options_;
  const Scenario& scenario_;
  const RobotSetup robot_;
  plant::LinkRobot* link_ = nullptr;  ///< the link robot inside agent_, if any
  Agent agent_;
  std::int64_t window_;
  Session session_;
  dds::PeerDirectory peers_;  ///< names intruders; created here, read by the listeners too
  dds::Qos sample_qos_, sample_writer_qos_, control_qos_;
  dds::Writer<wire::Hello> hello_writer_;
  dds::Writer<wire::Progress> progress_writer_;
  std::vector<std::unique_ptr<Inbound>> inbound_;
  std::vector<std::unique_ptr<Outbound>> outbound_;  ///< in the scenario's order of edges
  dds::Reader<wire::Grant> grant_reader_;
  dds::Reader<wire::Stop> stop_reader_;
  dds::SoleWriter clock_grants_{"the clock", peers_}, clock_stops_{"the clock", peers_};
  static constexpr int kMalformedControlLimit = 3;
  int malformed_control_ = 0;
  dds::ReadCondition stop_ready_;
  dds::GuardCondition wake_;  ///< set by the listener: finished or failed
  std::unique_ptr<dds::DataAvailableListener> grant_listener_;
  dds::WaitSet waitset_;
  RobotCsvWriter csv_;
  std::unique_ptr<NetworkTraceWriter> network_trace_;  ///< output.network_trace
  std::int64_t granted_ = 0;
  std::int64_t report_every_ = 1;
  std::vector<double> last_q_;
  Sample incoming_, outgoing_;
  Clock::time_point last_report_ = Clock::now(), last_step_ = Clock::now();

  std::mutex mutex_;  ///< guards the agent, its CSV and writers, and the flags below
  bool initial_sent_ = false, final_recorded_ = false, finishing_ = false;
  bool clock_seen_ = false;  ///< the clock's grant writer was matched once
  std::optional<Clock::time_point> clock_absent_since_;  ///< since when it is unmatched
  std::int64_t publish_blocked_count_ = 0;  ///< writes that found a history full (CONSENSUS_TRACE)
  std::optional<Stopped> failure_;  ///< raised in the receive thread, thrown by the main thread

  std::int64_t start_ns_ = 0;  ///< real time: the clock's start instant (CLOCK_MONOTONIC)
  std::optional<realtime::LoopStats> loop_;  ///< real time: the loop's figures
 public:
  realtime::HostGrant host_;  ///< real time: what the host granted (set by run_agent)
};

}  // namespace

int run_agent(const AgentOptions& options) {
  install_stop_signals();
  keep_freed_memory();
  if (!follow_parent(options.parent_pid)) {
    log_line("consensus-agent: robot " + std::to_string(options.robot) + ": the launcher (pid " +
             std::to_string(options.parent_pid) + ") is gone");
    return exit_code::kInterrupted;
  }
  const std::optional<Scenario> scenario =
      load_scenario_or_log(options.scenario_file, "consensus-agent", options.max_steps);
  if (!scenario) return exit_code::kBadInput;
  try {
    scenario->robot_index(options.robot);
  } catch (const std::exception& e) {
    log_line(std::string("consensus-agent: ") + e.what());
    return exit_code::kBadInput;
  }
  realtime::HostGrant host;
  if (options.realtime) {
    realtime::HostRequest request;
    request.cpu = options.cpu;
    // Before any thread exists: Cyclone's threads inherit the policy. Refusals are said once
    // per run, by the launcher.
    host = realtime::apply_host_settings(request);
  } else {
    use_batch_scheduling();  // before Cyclone's threads exist, so that they inherit it
  }
  try {
    AgentProcess process(options, *scenario);
    process.host_ = host;
    return process.run();
  } catch (const std::exception& e) {
    const std::string reason = error::naming_robot(e, options.robot);
    log_line("consensus-agent: " + reason);
    tell_launcher(options.report_fd, reason);
    return error::exit_status_of(e);
  }
}

}  // namespace consensus::run
