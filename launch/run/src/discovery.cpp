#include "consensus/runtime/discovery.hpp"

#include <fcntl.h>
#include <netinet/in.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <set>
#include <thread>

namespace consensus::runtime {

namespace {

std::string host_address(const Scenario& scenario, const std::string& host) {
  for (const HostSpec& h : scenario.hosts)
    if (h.name == host) return h.address;
  throw std::invalid_argument("host '" + host + "' is not in the scenario's hosts");
}

}  // namespace

bool udp_port_free(int port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return true;  // cannot tell: let Cyclone report it
  sockaddr_in address{};
  address.sin_family = AF_INET;
  // Loopback only: a port Cyclone holds on any address refuses this bind too.
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = htons(std::uint16_t(port));
  const bool free = ::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
  ::close(fd);
  return free;
}

PortChoiceLock::PortChoiceLock(std::chrono::milliseconds timeout) {
  // One lock file per machine and user; opened close-on-exec, so children never hold it.
  const std::string path = "/tmp/consensus-dds-ports-" + std::to_string(::getuid()) + ".lock";
  fd_ = ::open(path.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0600);
  if (fd_ < 0) return;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      ::close(fd_);
      fd_ = -1;
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

PortChoiceLock::~PortChoiceLock() {
  if (fd_ >= 0) ::close(fd_);  // closing releases the lock
}

void await_ports_bound(const ParticipantIndices& indices, int processes,
                       std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (int index = indices.base; index < indices.base + processes; ++index) {
    const int port = dds::discovery_port(indices.domain, index);
    while (udp_port_free(port) && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

int clock_participant_index(const ParticipantIndices& indices) { return indices.base; }

int robot_participant_index(const Scenario& scenario, int id, const ParticipantIndices& indices) {
  return indices.base + scenario.robot_index(id) + 1;
}

std::vector<dds::DiscoveryPeer> discovery_peers(const Scenario& scenario, int robot_id,
                                                const ParticipantIndices& indices, bool multi_host,
                                                const std::string& local_address) {
  auto address = [&](const std::string& host) {
    return multi_host ? host_address(scenario, host) : local_address;
  };
  std::vector<dds::DiscoveryPeer> peers;
  if (robot_id == 0) {
    for (const RobotSpec& r : scenario.robots)
      peers.push_back({address(r.host), robot_participant_index(scenario, r.id, indices)});
    return peers;
  }
  peers.push_back({address(scenario.clock_host), clock_participant_index(indices)});
  std::set<int> neighbours;
  for (const EdgeSpec& e : scenario.edges) {
    if (e.to == robot_id && e.from != robot_id) neighbours.insert(e.from);
    if (e.from == robot_id && e.to != robot_id) neighbours.insert(e.to);
  }
  for (int id : neighbours) {
    const RobotSpec& r = scenario.robots[std::size_t(scenario.robot_index(id))];
    peers.push_back({address(r.host), robot_participant_index(scenario, id, indices)});
  }
  return peers;
}

ParticipantIndices local_participant_indices(std::uint32_t domain, std::uint64_t run_id,
                                             int processes, std::uint32_t domain_spread) {
  const int slots = dds::kMaxFixedParticipantIndex + 2 - processes;  // possible bases
  if (processes < 1 || slots < 1 || domain_spread < 1) return {domain, 0};
  int ephemeral_low = 32768, ephemeral_high = 60999;
  std::ifstream("/proc/sys/net/ipv4/ip_local_port_range") >> ephemeral_low >> ephemeral_high;
  auto usable = [&](std::uint32_t d, int base) {
    for (int index = base; index < base + processes; ++index) {
      const int port = dds::discovery_port(d, index);
      if (port + 1 > 65535 || (port + 1 >= ephemeral_low && port <= ephemeral_high)) return false;
    }
    for (int index = base; index < base + processes; ++index) {
      const int port = dds::discovery_port(d, index);
      if (!udp_port_free(port) || !udp_port_free(port + 1)) return false;
    }
    return true;
  };
  const int first_base = int((run_id / domain_spread) * 37 % std::uint64_t(slots));
  for (std::uint32_t k = 0; k < domain_spread; ++k) {
    const std::uint32_t d = 1 + (domain - 1 + k) % domain_spread;
    for (int tried = 0; tried < slots; tried += processes) {
      const int base = (first_base + tried) % slots;
      if (usable(d, base)) return {d, base};
    }
  }
  return {domain, 0};
}

std::chrono::milliseconds scaled_default_timeout(int robots) {
  return std::chrono::milliseconds(30000 + 500 * std::max(0, robots));
}

std::chrono::milliseconds scaled_lease_duration(int robots) {
  return std::chrono::milliseconds(1000 + 50 * std::max(0, robots - 24));
}

}  // namespace consensus::runtime
