#include "consensus/run/discovery.hpp"

#include <fcntl.h>
#include <netinet/in.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "consensus/scenario/scenario.hpp"

using consensus::scenario::EdgeSpec;
using consensus::scenario::HostSpec;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;

namespace consensus::run {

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

std::string udp_port_holders(int port) {
  // /proc/net/udp lines: "sl local_address rem_address st ... uid timeout inode ..." with
  // local_address as HEXIP:HEXPORT.
  std::map<std::string, std::string> inode_address;
  std::ifstream table("/proc/net/udp");
  std::string line;
  std::getline(table, line);  // header
  while (std::getline(table, line)) {
    std::istringstream fields(line);
    std::string slot, local, remote, state, queues, timer, retransmits, uid, timeout, inode;
    fields >> slot >> local >> remote >> state >> queues >> timer >> retransmits >> uid >>
        timeout >> inode;
    const auto colon = local.find(':');
    if (colon == std::string::npos) continue;
    if (std::stoi(local.substr(colon + 1), nullptr, 16) != port) continue;
    const std::uint32_t ip = std::uint32_t(std::stoul(local.substr(0, colon), nullptr, 16));
    std::ostringstream dotted;  // the kernel prints the address in host byte order
    dotted << (ip & 255) << '.' << (ip >> 8 & 255) << '.' << (ip >> 16 & 255) << '.' << (ip >> 24);
    inode_address[inode] = dotted.str();
  }
  if (inode_address.empty()) return "";
  std::string holders;
  std::set<std::string> found;
  std::error_code error;
  for (const auto& process : std::filesystem::directory_iterator("/proc", error)) {
    const std::string pid = process.path().filename();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::error_code fd_error;
    for (const auto& fd : std::filesystem::directory_iterator(process.path() / "fd", fd_error)) {
      std::error_code link_error;
      const std::string target = std::filesystem::read_symlink(fd.path(), link_error).string();
      if (target.rfind("socket:[", 0) != 0) continue;
      const std::string inode = target.substr(8, target.size() - 9);
      const auto it = inode_address.find(inode);
      if (it == inode_address.end()) continue;
      std::ifstream cmdline(process.path() / "cmdline");
      std::string command((std::istreambuf_iterator<char>(cmdline)), {});
      for (char& ch : command)
        if (ch == '\0') ch = ' ';
      if (command.size() > 160) command = command.substr(0, 160) + "...";
      while (!command.empty() && command.back() == ' ') command.pop_back();
      if (!holders.empty()) holders += "; ";
      holders += "pid " + pid + " (" + command + ") on " + it->second;
      found.insert(inode);
    }
  }
  if (found.size() < inode_address.size()) {
    if (!holders.empty()) holders += "; ";
    holders += "a socket of another user or namespace";
  }
  return holders;
}

ProcessPorts::ProcessPorts(const Scenario& scenario, std::uint32_t domain_id,
                           std::optional<int> first)
    : domain(domain_id), first_port(first) {
  // A local run's block has a slot per process whatever hosts the scenario names.
  std::map<std::string, int> robots_on;  // per host, so far
  for (const RobotSpec& r : scenario.robots)
    robot_slots.push_back(first_port ? int(robot_slots.size()) + 1 : ++robots_on[r.host]);
}

int process_slot(const Scenario& scenario, int robot_id, const ProcessPorts& ports) {
  return robot_id == 0 ? 0 : ports.robot_slots.at(std::size_t(scenario.robot_index(robot_id)));
}

int discovery_port_of(const Scenario& scenario, int robot_id, const ProcessPorts& ports) {
  const int slot = process_slot(scenario, robot_id, ports);
  return ports.first_port ? *ports.first_port + 2 * slot : dds::discovery_port(ports.domain, slot);
}

std::vector<dds::DiscoveryPeer> discovery_peers(const Scenario& scenario, int robot_id,
                                                const ProcessPorts& ports, bool multi_host,
                                                const std::string& local_address) {
  auto address = [&](const std::string& host) {
    return multi_host ? host_address(scenario, host) : local_address;
  };
  std::vector<dds::DiscoveryPeer> peers;
  if (robot_id == 0) {
    for (const RobotSpec& r : scenario.robots)
      peers.push_back({address(r.host), discovery_port_of(scenario, r.id, ports)});
    return peers;
  }
  peers.push_back({address(scenario.clock_host), discovery_port_of(scenario, 0, ports)});
  std::set<int> neighbours;
  for (const EdgeSpec& e : scenario.edges) {
    if (e.to == robot_id && e.from != robot_id) neighbours.insert(e.from);
    if (e.from == robot_id && e.to != robot_id) neighbours.insert(e.to);
  }
  for (int id : neighbours) {
    const RobotSpec& r = scenario.robots[std::size_t(scenario.robot_index(id))];
    peers.push_back({address(r.host), discovery_port_of(scenario, id, ports)});
  }
  return peers;
}

dds::NetworkConfig process_config(const dds::NetworkConfig& base, const Scenario& scenario,
                                  int robot_id, const ProcessPorts& ports, bool multi_host) {
  dds::NetworkConfig config =
      dds::graph_discovery_config(base, discovery_peers(scenario, robot_id, ports, multi_host));
  if (ports.first_port)
    config.own_port = discovery_port_of(scenario, robot_id, ports);
  else
    config.participant_index = process_slot(scenario, robot_id, ports);
  return config;
}

dds::NetworkConfig tool_config(const dds::NetworkConfig& base, const Scenario& scenario,
                               const ProcessPorts& ports) {
  std::vector<dds::DiscoveryPeer> peers{{"127.0.0.1", discovery_port_of(scenario, 0, ports)}};
  for (const RobotSpec& r : scenario.robots)
    peers.push_back({"127.0.0.1", discovery_port_of(scenario, r.id, ports)});
  dds::NetworkConfig config = dds::graph_discovery_config(base, peers);
  config.ephemeral_ports = true;
  return config;
}

namespace {

/// Opens `path` (a folder) without following a symbolic link at its last component, making
/// it 0700 first if `make` and it is missing; checks it is this user's and private.
int open_private_folder(int at, const std::string& name, const std::string& path, bool make) {
  if (make && ::mkdirat(at, name.c_str(), 0700) != 0 && errno != EEXIST)
    throw std::runtime_error("cannot make the port lock folder " + path + ": " +
                             std::strerror(errno));
  const int fd = ::openat(at, name.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) {
    const int error = errno;
    struct stat link {};
    if (::fstatat(at, name.c_str(), &link, AT_SYMLINK_NOFOLLOW) == 0 && S_ISLNK(link.st_mode))
      throw std::runtime_error("the port lock folder " + path +
                               " is a symbolic link (someone else may have planted it): "
                               "refusing to follow it; remove it");
    throw std::runtime_error("cannot open the port lock folder " + path + ": " +
                             std::strerror(error));
  }
  struct stat info {};
  if (::fstat(fd, &info) != 0 || !S_ISDIR(info.st_mode)) {
    ::close(fd);
    throw std::runtime_error("the port lock folder " + path + " is not a folder");
  }
  if (info.st_uid != ::geteuid()) {
    ::close(fd);
    throw std::runtime_error("the port lock folder " + path + " belongs to uid " +
                             std::to_string(info.st_uid) + ", not to this user (uid " +
                             std::to_string(::geteuid()) +
                             "): refusing to use it; its owner must remove it");
  }
  // Our own folder, with a looser mode (made by hand, or under an old umask): tighten it.
  if ((info.st_mode & 077) != 0 && ::fchmod(fd, 0700) != 0) {
    const int error = errno;
    ::close(fd);
    throw std::runtime_error(
        "the port lock folder " + path +
        " is open to other users and cannot be made 0700: " + std::strerror(error));
  }
  return fd;
}

/// $XDG_RUNTIME_DIR, if it is set and a private folder of this user (as systemd makes it).
std::string private_runtime_dir() {
  const char* runtime = std::getenv("XDG_RUNTIME_DIR");
  if (!runtime || runtime[0] != '/') return "";
  struct stat info {};
  if (::lstat(runtime, &info) != 0 || !S_ISDIR(info.st_mode) || info.st_uid != ::geteuid() ||
      (info.st_mode & 077) != 0)
    return "";
  return runtime;
}

}  // namespace

LockFolder open_port_lock_folder() {
  const std::string runtime = private_runtime_dir();
  LockFolder folder;
  if (!runtime.empty()) {
    const int base = ::open(runtime.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (base < 0) throw std::runtime_error("cannot open " + runtime + ": " + std::strerror(errno));
    folder.path = runtime + "/consensus-dds-ports";
    try {
      folder.fd = open_private_folder(base, "consensus-dds-ports", folder.path, true);
    } catch (...) {
      ::close(base);
      throw;
    }
    ::close(base);
    return folder;
  }
  const int tmp = ::open("/tmp", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (tmp < 0) throw std::runtime_error(std::string("cannot open /tmp: ") + std::strerror(errno));
  const std::string user = "consensus-" + std::to_string(::geteuid());
  int user_fd = -1;
  try {
    user_fd = open_private_folder(tmp, user, "/tmp/" + user, true);
  } catch (...) {
    ::close(tmp);
    throw;
  }
  ::close(tmp);
  folder.path = "/tmp/" + user + "/dds-ports";
  try {
    folder.fd = open_private_folder(user_fd, "dds-ports", folder.path, true);
  } catch (...) {
    ::close(user_fd);
    throw;
  }
  ::close(user_fd);
  return folder;
}

std::string lock_holders(int fd) {
  struct stat info {};
  if (::fstat(fd, &info) != 0) return "";
  // "1: FLOCK  ADVISORY  WRITE 4711 08:01:1234567 0 EOF" (proc(5)); a blocked waiter's line
  // starts "1: -> FLOCK ...", and is no holder.
  char device[64];
  std::snprintf(device, sizeof device, "%02x:%02x:%lu", major(info.st_dev), minor(info.st_dev),
                (unsigned long)info.st_ino);
  std::ifstream locks("/proc/locks");
  std::string line, holders;
  std::set<std::string> seen;
  while (std::getline(locks, line)) {
    std::istringstream fields(line);
    std::string id, type, advisory, mode, pid, where;
    if (!(fields >> id >> type) || type == "->") continue;
    if (!(fields >> advisory >> mode >> pid >> where) || where != device) continue;
    if (!seen.insert(pid).second) continue;
    std::ifstream comm("/proc/" + pid + "/comm");
    std::string name;
    std::getline(comm, name);
    holders +=
        (holders.empty() ? "pid " : ", pid ") + pid + (name.empty() ? "" : " (" + name + ")");
  }
  return holders;
}

PortReservation::PortReservation(int count, std::uint64_t spread) {
  const int units_total = (dds::kReservedPortLast + 1 - dds::kReservedPortFirst) / kPortUnit;
  const int units = (count + kPortUnit - 1) / kPortUnit;
  const LockFolder folder = open_port_lock_folder();
  std::map<int, std::string> held;  // unit -> who holds it, for the message when none is free
  std::string refused;              // a lock file that cannot be opened (a planted link ...)
  auto lock_unit = [&](int unit) {
    const std::string name = std::to_string(dds::kReservedPortFirst + unit * kPortUnit);
    // 0600 whatever the umask: only this user's launches share these locks.
    const int fd =
        ::openat(folder.fd, name.c_str(), O_CREAT | O_RDONLY | O_NOFOLLOW | O_CLOEXEC, 0600);
    if (fd < 0) {
      if (refused.empty())
        refused = folder.path + "/" + name + ": " + std::strerror(errno) +
                  (errno == ELOOP ? " (a symbolic link: not followed)" : "");
      return -1;
    }
    struct stat info {};
    if (::fstat(fd, &info) == 0 && (info.st_mode & 07777) != 0600)
      (void)::fchmod(fd, 0600);  // made under an umask that took the owner's bits too
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      if (held.size() < 4) held[unit] = lock_holders(fd);
      ::close(fd);
      return -1;
    }
    return fd;
  };
  const int starts = units_total - units + 1;
  if (count >= 1 && starts >= 1) {
    const int first = int(spread % std::uint64_t(starts));
    for (int tried = 0; tried < starts; ++tried) {
      const int start = (first + tried) % starts;
      std::vector<int> fds;
      for (int u = start; u < start + units; ++u) {
        const int fd = lock_unit(u);
        if (fd < 0) break;
        fds.push_back(fd);
      }
      bool usable = int(fds.size()) == units;
      // Ours now: no other launch probes or uses them. Skip ports another program holds (or
      // a process of a killed launch that has not noticed yet).
      const int port = dds::kReservedPortFirst + start * kPortUnit;
      for (int p = port; usable && p < port + count; ++p) usable = udp_port_free(p);
      if (usable) {
        ::close(folder.fd);
        lock_fds_ = std::move(fds);
        first_port_ = port;
        return;
      }
      for (int fd : fds) ::close(fd);
    }
  }
  ::close(folder.fd);
  std::string who;
  for (const auto& [unit, holders] : held)
    who += (who.empty() ? "" : "; ") + folder.path + "/" +
           std::to_string(dds::kReservedPortFirst + unit * kPortUnit) + " is locked by " +
           (holders.empty() ? "a process /proc/locks does not name" : holders);
  throw std::runtime_error(
      "no block of " + std::to_string(count) + " free UDP ports in " +
      std::to_string(dds::kReservedPortFirst) + ".." + std::to_string(dds::kReservedPortLast) +
      " for the run's DDS participants (" +
      (who.empty() ? "other programs bind them" : who + (held.size() >= 4 ? "; ..." : "")) +
      (refused.empty() ? "" : "; cannot open " + refused) + ")");
}

PortReservation::~PortReservation() {
  for (int fd : lock_fds_) ::close(fd);  // closing releases the locks
}

std::chrono::milliseconds scaled_default_timeout(int robots) {
  return std::chrono::milliseconds(30000 + 500 * std::max(0, robots));
}

std::chrono::milliseconds scaled_silence_limit(int robots) {
  return std::chrono::milliseconds(1500 + 50 * std::max(0, robots - 24));
}

std::chrono::milliseconds scaled_lease_duration(int robots) {
  return scaled_silence_limit(robots) + kLeaseBeyondSilence;
}

}  // namespace consensus::run
