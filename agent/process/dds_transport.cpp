#include "dds_transport.hpp"

#include <algorithm>

#include "consensus/error/error.hpp"
#include "consensus/process/agent_run.hpp"
#include "consensus/run/process.hpp"

namespace consensus::run {

namespace wire = dds::wire;

struct DdsTransport::Inbound {
  Inbound(session::Session& session, int from, int self, const dds::Qos& qos,
          const dds::PeerDirectory& peers)
      : sender(from),
        topic(session.participant, dds::wire::sample_topic_name(from, self)),
        reader(session.participant, topic, qos),
        writer("robot " + std::to_string(from), peers) {}
  int sender;
  dds::Topic<wire::AgentSample> topic;
  dds::Reader<wire::AgentSample> reader;
  dds::SoleWriter writer;  ///< the writer matched at discovery, the only one accepted
  std::unique_ptr<dds::DataAvailableListener> listener;  ///< while listening
  std::uint32_t matches_seen = 0;                        ///< note_lost_matches
};

struct DdsTransport::Outbound {
  Outbound(session::Session& session, int self, int to, const dds::Qos& qos)
      : receiver(to),
        topic(session.participant, dds::wire::sample_topic_name(self, to)),
        writer(session.participant, topic, qos) {}
  int receiver;
  dds::Topic<wire::AgentSample> topic;
  dds::Writer<wire::AgentSample> writer;
  std::uint32_t matches_seen = 0;  ///< note_lost_matches
};

DdsTransport::DdsTransport(const Connection& connection, const scenario::Scenario& scenario,
                           int robot, int dof, std::int64_t window)
    : scenario_(scenario),
      robot_(robot),
      dof_(std::size_t(dof)),
      scenario_hash_(scenario::scenario_hash(scenario)),
      session_(connection, resolve_run_id(connection, scenario)),
      peers_(session_.participant),
      sample_qos_(dds::qos::sample_stream_lossless(sample_history_limit(scenario, window))),
      sample_writer_qos_(dds::qos::sample_stream_lossless_writer()),
      control_qos_(dds::qos::control()),
      hello_writer_(session_.participant, session_.hello,
                    session::Session::robot_control_writer_qos(robot)),
      progress_writer_(session_.participant, session_.progress,
                       session::Session::robot_control_writer_qos(robot)),
      grant_reader_(session_.participant, session_.grant, control_qos_),
      stop_reader_(session_.participant, session_.stop, control_qos_),
      stop_ready_(stop_reader_),
      wake_(session_.participant),
      waitset_(session_.participant) {
  waitset_.attach(stop_ready_, 2);
  waitset_.attach(wake_, 3);
  const process::RobotEdges edges = process::robot_edges(scenario, robot);
  for (int sender : edges.senders)
    inbound_.push_back(std::make_unique<Inbound>(session_, sender, robot, sample_qos_, peers_));
  for (int receiver : edges.receivers)
    outbound_.push_back(std::make_unique<Outbound>(session_, robot, receiver, sample_writer_qos_));
}

DdsTransport::~DdsTransport() { listen(nullptr, false); }

template <class Check>
bool DdsTransport::trusted(Check&& check) {
  try {
    return check();
  } catch (const dds::Intruder& e) {
    throw error::Error(error::Kind::Failure, e.what(), error::Context{robot_, {}, {}});
  }
}

std::string DdsTransport::unmatched() {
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
}

void DdsTransport::hello(bool ready) {
  wire::Hello hello{};
  hello.robot = robot_;
  hello.protocol_version = wire::kProtocolVersion;
  hello.run_id = session_.run_id;
  hello.dof = std::int32_t(dof_);
  hello.scenario_hash = wire::borrow(scenario_hash_);
  hello.ready = ready;
  hello_writer_.write(hello);
}

void DdsTransport::listen(process::TransportEvents* events, bool grants) {
  if (!events) {
    grant_listener_.reset();  // each waits for a call in progress
    for (auto& in : inbound_) in->listener.reset();
    return;
  }
  for (std::size_t j = 0; j < inbound_.size(); ++j)
    inbound_[j]->listener = std::make_unique<dds::DataAvailableListener>(
        inbound_[j]->reader, [events, j] { events->on_samples(j); });
  if (grants)
    grant_listener_ = std::make_unique<dds::DataAvailableListener>(
        grant_reader_, [events] { events->on_grants(); });
}

// The writer profile never blocks: a full history fails the write at once with a timeout.
bool DdsTransport::send(std::size_t out_edge, const process::SampleBatch& batch) {
  Outbound& out = *outbound_.at(out_edge);
  wire::AgentSample message = wire::make_agent_sample(
      session_.run_id, batch.robot, batch.first_step, double(batch.first_step) * scenario_.step,
      batch.q, batch.vhat, batch.qdot_r, dof_, batch.count);
  message.sent_ns = batch.sent_ns;
  try {
    out.writer.write(message);
  } catch (const dds::Error& e) {
    if (e.code() != dds::retcode::kTimeout) throw;
    return false;
  }
  return true;
}

void DdsTransport::wait_for_acks(std::size_t out_edge, std::chrono::milliseconds limit) {
  dds::wait_for_acks(outbound_.at(out_edge)->writer, limit);
}

// Each message is checked in form (protocol, run id, count x dof finite values) before its
// samples are handed on; the agent checks the stream (sender, order, horizon). A bad message
// cannot just be dropped, the stream would lose a sample: it ends the run, naming what was
// wrong.
void DdsTransport::take_samples(std::size_t in_edge,
                                const std::function<void(const process::SampleBatch&)>& each) {
  Inbound& in = *inbound_.at(in_edge);
  in.reader.take([&](const wire::AgentSample& m, const dds::SampleInfo& info) {
    trusted([&] {
      in.writer.check(in.reader, info);
      return true;
    });
    // Robot and first step as the message says: the agent's SampleStream judges them.
    const wire::SampleExpectation form{session_.run_id, m.robot, dof_, m.step, scenario_.steps};
    try {
      wire::check_agent_sample(m, form);
    } catch (const wire::Malformed& e) {
      throw error::Error(error::Kind::Failure, e.what(), error::Context{robot_, {}, {}});
    }
    process::SampleBatch batch;
    batch.robot = m.robot;
    batch.first_step = m.step;
    batch.count = m.count;
    const wire::SampleView values = wire::batch_view(m);
    batch.q = values.q;
    batch.vhat = values.vhat;
    batch.qdot_r = values.qdot_r;
    batch.sent_ns = m.sent_ns;
    each(batch);
  });
}

void DdsTransport::drop_samples(std::size_t in_edge) {
  inbound_.at(in_edge)->reader.take([](const wire::AgentSample&) {});
}

void DdsTransport::take_grants(const std::function<void(const process::Grant&)>& each) {
  grant_reader_.take([&](const wire::Grant& g, const dds::SampleInfo& info) {
    trusted([&] {
      clock_grants_.check(grant_reader_, info);
      return true;
    });
    process::Grant grant;
    try {
      wire::check_grant(g, session_.run_id, scenario_.steps);
      grant.until_step = g.until_step;
      grant.start_ns = g.start_ns;
    } catch (const wire::Malformed& e) {
      grant.malformed = e.what();
    }
    each(grant);
  });
}

// A stream matched again after DDS had lost it. DDS loses a live peer when its participant
// lease expires without word from it: a process stalled longer than the lease
// (docs/architecture.md, "Topics and QoS"). A writer that lost its reader dropped what that
// reader had not acknowledged (a volatile writer keeps samples only for the readers it knows)
// and, matched again, counts all it wrote as delivered: that stream now skips samples, and its
// receiver fails on them. Said once per new match, so that such a failure has its cause in the
// run's log.
void DdsTransport::note_lost_matches() {
  const std::string self = "consensus-agent: robot " + std::to_string(robot_) + ": DDS lost ";
  const std::string why =
      " and matched it again (a participant lease expired: was a process "
      "stalled?)";
  for (auto& out : outbound_) {
    const std::uint32_t total = dds::publication_matched(out->writer).total_count;
    if (out->matches_seen > 0 && total > out->matches_seen)
      run::log_line(self + "the sample reader of robot " + std::to_string(out->receiver) + why +
                    "; the samples it had not acknowledged are lost");
    out->matches_seen = std::max(out->matches_seen, total);
  }
  for (auto& in : inbound_) {
    const std::uint32_t total = dds::subscription_matched(in->reader).total_count;
    if (in->matches_seen > 0 && total > in->matches_seen)
      run::log_line(self + "the sample writer of robot " + std::to_string(in->sender) + why);
    in->matches_seen = std::max(in->matches_seen, total);
  }
}

// Every writer this agent reads from is the one it matched first: its in-neighbours' sample
// writers and the clock's grant and stop writers.
void DdsTransport::take_stops(const std::function<void(const process::StopOrder&)>& each) {
  for (auto& in : inbound_) trusted([&] { return in->writer.check(in->reader); });
  note_lost_matches();
  trusted([&] { return clock_grants_.check(grant_reader_); });
  trusted([&] { return clock_stops_.check(stop_reader_); });
  stop_reader_.take([&](const wire::Stop& s, const dds::SampleInfo& info) {
    trusted([&] {
      clock_stops_.check(stop_reader_, info);
      return true;
    });
    process::StopOrder stop;
    try {
      wire::check_stop(s, session_.run_id);
      stop.horizon = s.reason == wire::kStopHorizon;
      stop.reason = wire::quoted(s.reason_text);
    } catch (const wire::Malformed& e) {
      stop.malformed = e.what();
    }
    each(stop);
  });
}

// The clock's grant writer, once matched, is matched until the clock leaves DDS: at its exit,
// or a participant lease (run::scaled_lease_duration) after it was killed.
bool DdsTransport::clock_present() {
  return dds::subscription_matched(grant_reader_).current_count > 0;
}

void DdsTransport::report(const process::ProgressReport& r) {
  static const std::vector<double> none;
  const std::int32_t status = r.status == process::ProgressStatus::Done ? wire::kProgressDone
                              : r.status == process::ProgressStatus::Failed
                                  ? wire::kProgressFailed
                                  : wire::kProgressRunning;
  wire::Progress p = session::make_progress(session_.run_id, robot_, r.completed_step, status,
                                            r.message, r.q ? *r.q : none);
  if (r.realtime) {
    p.deadline_misses = r.deadline_misses;
    p.worst_jitter_ns = r.worst_jitter_ns;
    p.late_samples = r.late_samples;
    p.sent_ns = r.sent_ns;
  }
  progress_writer_.write(p);
}

void DdsTransport::wait_for_report_delivery(std::chrono::milliseconds limit) {
  dds::wait_for_acks(progress_writer_, limit);
}

void DdsTransport::wait(std::chrono::milliseconds limit) {
  waitset_.wait(limit, triggered_);
  wake_.take();
}

void DdsTransport::wake() { wake_.set(); }

}  // namespace consensus::run
