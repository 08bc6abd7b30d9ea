#include "consensus/session/session.hpp"

#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "consensus/dds/dds.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/process.hpp"

namespace consensus::session {

using run::Connection;
using run::run_tag;
using run::udp_port_holders;

std::string connection_xml(const Connection& connection, std::uint64_t run_id) {
  if (connection.dds_config_file.empty()) {
    dds::NetworkConfig config;  // loopback only, multicast off
    config.tag = run_tag(run_id);
    config.max_participant_index = dds::participant_index_for(32);
    // Longer than the clock's silence limit, as the launcher's configs: a stalled process is
    // named by the clock before DDS drops its matches (docs/architecture.md, "Topics and QoS").
    config.lease_duration = run::scaled_lease_duration(32);
    return dds::cyclone_xml(config);
  }
  std::ifstream in(connection.dds_config_file);
  if (!in) throw std::runtime_error("cannot read DDS config " + connection.dds_config_file);
  std::ostringstream xml;
  xml << in.rdbuf();
  return xml.str();
}

namespace {

// Cyclone only says "dds_create_domain: Error" when the fixed ports of a participant index
// are taken; name the ports and the likely cause.
dds::Domain open_domain(const Connection& connection, std::uint64_t run) {
  const std::string xml = connection_xml(connection, run);
  try {
    return dds::Domain(connection.domain_id, xml);
  } catch (const dds::Error& e) {
    const std::string_view open_tag = "<ParticipantIndex>", base_tag = "<Base>";
    const auto open = xml.find(open_tag);
    const auto close = xml.find("</ParticipantIndex>");
    if (open == std::string::npos || close == std::string::npos) throw;
    const std::string text = xml.substr(open + open_tag.size(), close - open - open_tag.size());
    if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos) throw;
    // A port of its own (Ports/Base, local runs) or the default mapping of a fixed index.
    const auto base = xml.find(base_tag);
    const int port = base != std::string::npos
                         ? std::stoi(xml.substr(base + base_tag.size()))
                         : dds::discovery_port(connection.domain_id, std::stoi(text));
    // Name who holds them now (the true cause), or say that nobody does.
    std::string holders;
    for (int p : {port, port + 1}) {
      const std::string h = udp_port_holders(p);
      holders += (holders.empty() ? "" : ", ") + std::to_string(p) + ": " +
                 (h.empty() ? std::string("free now") : h);
    }
    throw std::runtime_error("cannot open DDS domain " + std::to_string(connection.domain_id) +
                             " as participant index " + text + " (UDP ports " +
                             std::to_string(port) + " and " + std::to_string(port + 1) +
                             "; holders " + holders + ") [" + e.what() + "]");
  }
}

std::optional<dds::SecurityFiles> security_of(const Connection& connection) {
  if (connection.security_dir.empty()) return std::nullopt;
  if (connection.security_participant.empty())
    throw std::logic_error("Connection: security_dir without security_participant");
  return dds::security_files(connection.security_dir, connection.security_participant);
}
}  // namespace

struct Session::Entities {
  Entities(const Connection& connection, std::uint64_t run)
      : security(security_of(connection)),
        domain(open_domain(connection, run)),
        participant(domain, security ? &*security : nullptr),
        hello(participant, dds::wire::kHelloTopic),
        grant(participant, dds::wire::kGrantTopic),
        progress(participant, dds::wire::kProgressTopic),
        stop(participant, dds::wire::kStopTopic) {}

  std::optional<dds::SecurityFiles> security;
  dds::Domain domain;
  dds::Participant participant;
  dds::Topic<dds::wire::Hello> hello;
  dds::Topic<dds::wire::Grant> grant;
  dds::Topic<dds::wire::Progress> progress;
  dds::Topic<dds::wire::Stop> stop;
};

Session::Session(const Connection& connection, std::uint64_t run)
    : entities_(std::make_unique<Entities>(connection, run)),
      run_id(run),
      security(entities_->security ? &*entities_->security : nullptr),
      participant(entities_->participant),
      hello(entities_->hello),
      grant(entities_->grant),
      progress(entities_->progress),
      stop(entities_->stop) {}

Session::~Session() = default;

dds::Qos Session::robot_control_writer_qos(int robot) {
  return dds::qos::in_partitions(dds::qos::control(), {dds::wire::robot_partition(robot)});
}

dds::Qos Session::robots_control_reader_qos(const std::vector<int>& robots) {
  std::vector<std::string> partitions;
  for (int r : robots) partitions.push_back(dds::wire::robot_partition(r));
  return dds::qos::in_partitions(dds::qos::control(), partitions);
}

dds::wire::Progress make_progress(std::uint64_t run_id, int robot, std::int64_t step,
                                  std::int32_t status, const std::string& message,
                                  const std::vector<double>& q) {
  dds::wire::Progress p{};
  p.robot = robot;
  p.run_id = run_id;
  p.completed_step = step;
  p.status = status;
  p.message = dds::wire::borrow(message);
  p.q = dds::wire::borrow(q);
  return p;
}

}  // namespace consensus::session
