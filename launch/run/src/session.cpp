#include "consensus/runtime/session.hpp"

#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>

namespace consensus::runtime {

std::string connection_xml(const Connection& connection, std::uint64_t run_id) {
  if (connection.dds_config_file.empty()) {
    dds::NetworkConfig config;  // loopback only, multicast off
    config.tag = run_tag(run_id);
    config.max_participant_index = dds::participant_index_for(32);
    return dds::cyclone_xml(config);
  }
  std::ifstream in(connection.dds_config_file);
  if (!in) throw std::runtime_error("cannot read DDS config " + connection.dds_config_file);
  std::ostringstream xml;
  xml << in.rdbuf();
  return xml.str();
}

namespace {
std::optional<dds::SecurityFiles> security_of(const Connection& connection) {
  if (connection.security_dir.empty()) return std::nullopt;
  if (connection.security_participant.empty())
    throw std::logic_error("Connection: security_dir without security_participant");
  return dds::security_files(connection.security_dir, connection.security_participant);
}
}  // namespace

Session::Session(const Connection& connection, std::uint64_t run)
    : run_id(run),
      security(security_of(connection)),
      domain(connection.domain_id, connection_xml(connection, run)),
      participant(domain, security ? &*security : nullptr),
      hello(participant, dds::wire::kHelloTopic),
      grant(participant, dds::wire::kGrantTopic),
      progress(participant, dds::wire::kProgressTopic),
      stop(participant, dds::wire::kStopTopic) {}

std::string Session::sample_topic_name(int robot) { return dds::wire::sample_topic_name(robot); }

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

}  // namespace consensus::runtime
