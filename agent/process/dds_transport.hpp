#pragma once
// The agent's Transport over DDS, on the run's session: one sample topic per directed edge
// (one writer, one reader), the robot's Hello and Progress writers, the clock's Grant and Stop
// readers. Here alone the agent meets wire types and DDS trust: every writer it reads from is
// the one it matched first (else "another process is publishing as robot 5"), every message
// is checked in form (protocol, run id, values) before its samples are handed on.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "consensus/dds/dds.hpp"
#include "consensus/process/transport.hpp"
#include "consensus/session/session.hpp"

namespace consensus::run {

class DdsTransport final : public process::Transport {
 public:
  /// Robot `robot` (`dof` joints) of `scenario` with the clock's grant window `window`; its
  /// edges in the order of process::robot_edges.
  DdsTransport(const Connection& connection, const scenario::Scenario& scenario, int robot, int dof,
               std::int64_t window);
  ~DdsTransport() override;

  /// A secure run (the clock may briefly vanish while a handshake is redone).
  bool secure() const { return (session_.security != nullptr); }

  std::string unmatched() override;
  void hello(bool ready) override;
  void listen(process::TransportEvents* events, bool grants) override;
  bool send(std::size_t out_edge, const process::SampleBatch& batch) override;
  void wait_for_acks(std::size_t out_edge, std::chrono::milliseconds limit) override;
  void take_samples(std::size_t in_edge,
                    const std::function<void(const process::SampleBatch&)>& each) override;
  void drop_samples(std::size_t in_edge) override;
  void take_grants(const std::function<void(const process::Grant&)>& each) override;
  void take_stops(const std::function<void(const process::StopOrder&)>& each) override;
  bool clock_present() override;
  void report(const process::ProgressReport& report) override;
  void wait_for_report_delivery(std::chrono::milliseconds limit) override;
  void wait(std::chrono::milliseconds limit) override;
  void wake() override;

 private:
  struct Inbound;
  struct Outbound;
  /// Logs each sample stream that DDS lost and matched again since the last call.
  void note_lost_matches();
  /// Runs `check` (a SoleWriter check); an intruder becomes an Error about this robot.
  template <class Check>
  bool trusted(Check&& check);

  const scenario::Scenario& scenario_;
  int robot_;
  std::size_t dof_;
  std::string scenario_hash_;
  session::Session session_;
  dds::PeerDirectory peers_;  ///< names intruders; read by the listeners too
  dds::Qos sample_qos_, sample_writer_qos_, control_qos_;
  dds::Writer<dds::wire::Hello> hello_writer_;
  dds::Writer<dds::wire::Progress> progress_writer_;
  dds::Reader<dds::wire::Grant> grant_reader_;
  dds::Reader<dds::wire::Stop> stop_reader_;
  dds::SoleWriter clock_grants_{"the clock", peers_}, clock_stops_{"the clock", peers_};
  dds::ReadCondition stop_ready_;
  dds::GuardCondition wake_;
  dds::WaitSet waitset_;
  std::vector<std::unique_ptr<Inbound>> inbound_;
  std::vector<std::unique_ptr<Outbound>> outbound_;
  std::unique_ptr<dds::DataAvailableListener> grant_listener_;
  std::vector<std::intptr_t> triggered_;
};

}  // namespace consensus::run
