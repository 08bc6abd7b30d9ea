#include "dds_clock_transport.hpp"

#include "consensus/run/connection.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/process.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::clock {

namespace wire = dds::wire;
using run::run_tag;

namespace {

// Hello and Progress of every robot of the scenario, each in its own partition.
dds::Qos robots_qos(const scenario::Scenario& scenario) {
  std::vector<int> ids;
  for (const scenario::RobotSpec& r : scenario.robots) ids.push_back(r.id);
  return session::Session::robots_control_reader_qos(ids);
}

}  // namespace

DdsClockTransport::DdsClockTransport(const run::Connection& connection,
                                     const scenario::Scenario& scenario)
    : last_step_(scenario.steps),
      session_(connection, resolve_run_id(connection, scenario)),
      peers_(session_.participant),
      senders_(peers_),
      control_qos_(dds::qos::control()),
      grant_writer_(session_.participant, session_.grant, control_qos_),
      stop_writer_(session_.participant, session_.stop, control_qos_),
      grant_monitor_(session_.participant, session_.grant, control_qos_),
      clocks_("the clock", peers_),
      hello_reader_(session_.participant, session_.hello, robots_qos(scenario)),
      progress_reader_(session_.participant, session_.progress, robots_qos(scenario)),
      hello_ready_(hello_reader_),
      wake_(session_.participant),
      waitset_(session_.participant) {
  for (const scenario::RobotSpec& robot : scenario.robots)
    dofs_[robot.id] = std::size_t(robot.dof());
  waitset_.attach(hello_ready_, 1);
  waitset_.attach(wake_, 2);
  // Agents before protocol 4 said Hello in the default partition, which the reader above
  // does not hear: without this one an old agent would end in a discovery timeout instead of
  // a refusal that names its protocol. Secure runs' permissions allow no such reader (and an
  // old agent there fails its own access control).
  if (!session_.security)
    unpartitioned_hellos_.emplace(session_.participant, session_.hello, control_qos_);
}

DdsClockTransport::~DdsClockTransport() { listen(nullptr); }

// Two honest launches meet only when they share a run id: the refusal says how that happens.
template <class Check>
void DdsClockTransport::trusted(Check&& check) {
  try {
    check();
  } catch (const dds::Intruder& e) {
    throw Refused(std::string(e.what()) +
                  " (unless that is an intruder: another launch uses run id " +
                  run_tag(session_.run_id) + ", i.e. the same --run-id)");
  }
}

void DdsClockTransport::refuse_other_protocol(const wire::Hello& h) {
  try {
    wire::check_protocol(h.robot, h.protocol_version, "the clock");
  } catch (const wire::Malformed& e) {
    throw Refused(std::string(e.what()) + ": refused");
  }
}

void DdsClockTransport::take_hellos(const std::function<void(const Hello&)>& each) {
  if (unpartitioned_hellos_)
    unpartitioned_hellos_->take([&](const wire::Hello& h, const dds::SampleInfo& info) {
      if (h.run_id != session_.run_id) return;  // a stray process of another run
      refuse_other_protocol(h);
      // names the writer: not robot_N's
      trusted([&] { senders_.check(*unpartitioned_hellos_, info, h.robot); });
    });
  hello_reader_.take([&](const wire::Hello& h, const dds::SampleInfo& info) {
    if (h.run_id != session_.run_id) return;  // a stray process of another run
    const auto dof = dofs_.find(h.robot);
    if (dof != dofs_.end()) {  // the supervisor refuses a robot of another scenario
      trusted([&] { senders_.check(hello_reader_, info, h.robot); });
      refuse_other_protocol(h);
      try {
        wire::check_hello(h, session_.run_id, dof->second);
      } catch (const wire::Malformed& e) {
        throw Refused(std::string(e.what()) + ": refused");
      }
    }
    each(Hello{h.robot, h.ready, h.scenario_hash ? h.scenario_hash : ""});
  });
}

void DdsClockTransport::take_progress(const std::function<void(const Progress&)>& each) {
  progress_reader_.take([&](const wire::Progress& p, const dds::SampleInfo& info) {
    Progress progress;
    progress.robot = p.robot;
    const auto dof = dofs_.find(p.robot);
    if (dof == dofs_.end()) {  // counted by the supervisor
      each(progress);
      return;
    }
    trusted([&] { senders_.check(progress_reader_, info, p.robot); });
    try {
      wire::check_progress(p, session_.run_id, dof->second, last_step_);
    } catch (const wire::Malformed& e) {
      progress.malformed = e.what();
      each(progress);
      return;
    }
    progress.completed_step = p.completed_step;
    progress.status = p.status == wire::kProgressDone     ? RobotStatus::Done
                      : p.status == wire::kProgressFailed ? RobotStatus::Failed
                                                          : RobotStatus::Running;
    if (progress.status == RobotStatus::Failed) progress.message = wire::quoted(p.message);
    progress.q = wire::progress_q(p);
    if (p.sent_ns > 0) {
      progress.deadline_misses = p.deadline_misses;
      progress.late_samples = p.late_samples;
      progress.worst_jitter_ns = p.worst_jitter_ns;
      progress.sent_ns = p.sent_ns;
    }
    each(progress);
  });
}

// A second clock of this run (another launch with the same run id) ends it, naming both.
void DdsClockTransport::check_other_clocks() {
  trusted([&] { clocks_.check(grant_monitor_); });
}

void DdsClockTransport::listen(ClockEvents* events) {
  if (!events) {
    progress_listener_.reset();  // waits for a call in progress
    return;
  }
  progress_listener_ = std::make_unique<dds::DataAvailableListener>(
      progress_reader_, [events] { events->on_progress(); });
}

void DdsClockTransport::grant(std::int64_t until_step, std::int64_t start_ns) {
  wire::Grant message{};
  message.run_id = session_.run_id;
  message.until_step = until_step;
  message.start_ns = start_ns;
  grant_writer_.write(message);
}

void DdsClockTransport::stop(StopReason reason, const std::string& text,
                             std::chrono::milliseconds delivery) {
  wire::Stop message{};
  message.run_id = session_.run_id;
  message.reason = reason == StopReason::Horizon       ? wire::kStopHorizon
                   : reason == StopReason::Interrupted ? wire::kStopInterrupted
                                                       : wire::kStopFailure;
  message.reason_text = wire::borrow(text);
  stop_writer_.write(message);
  if (delivery.count() > 0) dds::wait_for_acks(stop_writer_, delivery);
}

void DdsClockTransport::wait(std::chrono::milliseconds limit) {
  waitset_.wait(limit, triggered_);
  wake_.take();
}

void DdsClockTransport::wake() { wake_.set(); }

}  // namespace consensus::clock
