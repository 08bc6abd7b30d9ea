#pragma once
// The clock's ClockTransport over DDS, on the run's session: the robots' Hello and Progress
// readers (each robot in its own partition), the Grant and Stop writers, and a Grant reader
// that sees any second clock. Here alone the clock meets wire types and DDS trust: each robot
// id belongs to the participant that spoke for it first, and every message is checked in form
// before it is handed on.
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "consensus/clock/clock_transport.hpp"
#include "consensus/dds/dds.hpp"
#include "consensus/session/session.hpp"

namespace consensus::clock {

class DdsClockTransport final : public ClockTransport {
 public:
  DdsClockTransport(const run::Connection& connection, const scenario::Scenario& scenario);
  ~DdsClockTransport() override;

  void take_hellos(const std::function<void(const Hello&)>& each) override;
  void take_progress(const std::function<void(const Progress&)>& each) override;
  void check_other_clocks() override;
  void listen(ClockEvents* events) override;
  void grant(std::int64_t until_step, std::int64_t start_ns) override;
  void stop(StopReason reason, const std::string& text,
            std::chrono::milliseconds delivery) override;
  void wait(std::chrono::milliseconds limit) override;
  void wake() override;

 private:
  /// Runs `check` (a trust check); an intruder is refused, with a hint for honest clashes.
  template <class Check>
  void trusted(Check&& check);
  void refuse_other_protocol(const dds::wire::Hello& h);

  std::map<int, std::size_t> dofs_;  ///< the scenario's robots and their dof
  std::int64_t last_step_;
  session::Session session_;
  dds::PeerDirectory peers_;      ///< names intruders; read by the listener too
  dds::ParticipantPins senders_;  ///< which participant speaks for which robot
  dds::Qos control_qos_;
  dds::Writer<dds::wire::Grant> grant_writer_;
  dds::Writer<dds::wire::Stop> stop_writer_;
  /// Reads the grant topic only to see who else writes it: created after grant_writer_, it
  /// matches that local writer first, so any other writer is a second clock of the same run.
  dds::Reader<dds::wire::Grant> grant_monitor_;
  dds::SoleWriter clocks_;
  dds::Reader<dds::wire::Hello> hello_reader_;
  /// Plain runs: Hellos in the default partition, i.e. from agents before protocol 4.
  std::optional<dds::Reader<dds::wire::Hello>> unpartitioned_hellos_;
  dds::Reader<dds::wire::Progress> progress_reader_;
  dds::ReadCondition hello_ready_;
  dds::GuardCondition wake_;
  dds::WaitSet waitset_;
  std::unique_ptr<dds::DataAvailableListener> progress_listener_;
  std::vector<std::intptr_t> triggered_;
};

}  // namespace consensus::clock
