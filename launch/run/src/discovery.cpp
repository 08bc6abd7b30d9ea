#include "consensus/runtime/discovery.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <set>

namespace consensus::runtime {

namespace {

std::string host_address(const Scenario& scenario, const std::string& host) {
  for (const HostSpec& h : scenario.hosts)
    if (h.name == host) return h.address;
  throw std::invalid_argument("host '" + host + "' is not in the scenario's hosts");
}

bool udp_port_free(int port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return true;  // cannot tell: let Cyclone report it
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_ANY);
  address.sin_port = htons(std::uint16_t(port));
  const bool free = ::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
  ::close(fd);
  return free;
}

}  // namespace

int robot_participant_index(const Scenario& scenario, int id) {
  return scenario.robot_index(id) + 1;
}

std::vector<dds::DiscoveryPeer> discovery_peers(const Scenario& scenario, int robot_id,
                                                bool multi_host, const std::string& local_address) {
  auto address = [&](const std::string& host) {
    return multi_host ? host_address(scenario, host) : local_address;
  };
  std::vector<dds::DiscoveryPeer> peers;
  if (robot_id == 0) {
    for (const RobotSpec& r : scenario.robots)
      peers.push_back({address(r.host), robot_participant_index(scenario, r.id)});
    return peers;
  }
  peers.push_back({address(scenario.clock_host), kClockParticipantIndex});
  std::set<int> neighbours;
  for (const EdgeSpec& e : scenario.edges) {
    if (e.to == robot_id && e.from != robot_id) neighbours.insert(e.from);
    if (e.from == robot_id && e.to != robot_id) neighbours.insert(e.to);
  }
  for (int id : neighbours) {
    const RobotSpec& r = scenario.robots[std::size_t(scenario.robot_index(id))];
    peers.push_back({address(r.host), robot_participant_index(scenario, id)});
  }
  return peers;
}

bool participant_ports_free(std::uint32_t domain, int processes) {
  for (int index = 0; index < processes; ++index) {
    const int port = dds::discovery_port(domain, index);
    if (!udp_port_free(port) || !udp_port_free(port + 1)) return false;
  }
  return true;
}

std::chrono::milliseconds scaled_default_timeout(int robots) {
  return std::chrono::milliseconds(30000 + 500 * std::max(0, robots));
}

}  // namespace consensus::runtime
