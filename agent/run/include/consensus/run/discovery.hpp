#pragma once
// Discovery that follows the communication graph (docs/architecture.md, "Run isolation and the
// DDS configuration"). Every process of a run listens on
// fixed ports (ProcessPorts) and has its own config whose unicast peers are exactly the
// participants it must match: an agent its in- and out-neighbours and the clock, the clock
// every agent. Without multicast Cyclone discovers only those, so start-up no longer costs SPDP
// and SEDP between all pairs of processes.
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "consensus/dds/config.hpp"

namespace consensus::scenario {
struct Scenario;
}  // namespace consensus::scenario

namespace consensus::run {

/// Where a run's participants listen; every process has a slot on its host: the clock 0, a
/// robot 1 + the number of robots before it in the scenario on the same host (locally: its
/// position + 1).
/// - A local run: ports the launcher reserved (PortReservation), slot s on first_port + 2 s
///   (discovery; data on the next port), written as the process's own Cyclone port base.
/// - A multi-host run: fixed participant index s in `domain` with Cyclone's default port
///   mapping, which every host computes alike without talking to the others (per host, so
///   Cyclone's 121 indices bound the processes of one host, not of the run).
struct ProcessPorts {
  ProcessPorts() = default;
  ProcessPorts(const scenario::Scenario& scenario, std::uint32_t domain,
               std::optional<int> first_port);
  std::uint32_t domain = 0;
  std::optional<int> first_port;  ///< set for a local run
  std::vector<int> robot_slots;   ///< by scenario position
};
/// The slot of the clock (`robot_id` 0) or of robot `robot_id`.
int process_slot(const scenario::Scenario& scenario, int robot_id, const ProcessPorts& ports);
/// Its unicast discovery port.
int discovery_port_of(const scenario::Scenario& scenario, int robot_id, const ProcessPorts& ports);

/// The participants the clock (`robot_id` 0) or robot `robot_id` must discover. Their address
/// is `local_address` for a local run, their host's address for a multi-host run.
std::vector<dds::DiscoveryPeer> discovery_peers(const scenario::Scenario& scenario, int robot_id,
                                                const ProcessPorts& ports, bool multi_host,
                                                const std::string& local_address = "127.0.0.1");

/// The Cyclone config of the clock (`robot_id` 0) or robot `robot_id`: `base` with its own
/// fixed port and exactly the peers it must match.
dds::NetworkConfig process_config(const dds::NetworkConfig& base,
                                  const scenario::Scenario& scenario, int robot_id,
                                  const ProcessPorts& ports, bool multi_host);

/// The config for tools that join a local run (its dds.xml): ephemeral ports of their own (they
/// can take nobody's) and every process of the run as a peer.
dds::NetworkConfig tool_config(const dds::NetworkConfig& base, const scenario::Scenario& scenario,
                               const ProcessPorts& ports);

/// Whether nothing holds UDP `port` on 127.0.0.1 (or on every address) right now.
bool udp_port_free(int port);

/// Who holds UDP `port` (any address) on this host now, from /proc/net/udp and the processes'
/// open sockets: "pid 123 (consensus-agent --id 4 ...) on 0.0.0.0", several joined by "; ",
/// "a socket of another user or namespace" when the socket is seen but not its process, ""
/// when nothing holds it.
std::string udp_port_holders(int port);

/// The folder of this user's port locks: $XDG_RUNTIME_DIR/consensus-dds-ports when
/// XDG_RUNTIME_DIR is set and is a folder of this user that only they can enter, else
/// /tmp/consensus-<uid>/dds-ports. Each level that this code makes is made 0700; the
/// folders are opened without following symbolic links and must belong to the user with no
/// access for group or others (the user's own folder with a looser mode is tightened).
/// Returns an O_DIRECTORY descriptor of the lock folder and its path; throws
/// std::runtime_error naming the folder and what is wrong with it.
struct LockFolder {
  int fd = -1;
  std::string path;
};
LockFolder open_port_lock_folder();

/// "pid 123 (consensus-launch)" for each process /proc/locks says holds a lock on the file
/// open as `fd` (matched by device and inode), joined by ", "; "" if none is listed.
std::string lock_holders(int fd);

/// A block of `count` consecutive UDP ports in dds::kReservedPortFirst..kReservedPortLast held
/// for one local run, as long as this object lives (the launcher keeps it until its children
/// are gone). The range is disjoint from every port Cyclone's default mapping gives any domain
/// and index (so no `ParticipantIndex auto` participant, of this run or another program, can
/// take one) and from the ephemeral range. Launches exclude each other with one lock file per
/// unit of kPortUnit ports (flock, released by the kernel when the launcher dies, so a killed
/// launch never leaks its block); a unit another program holds a port of is skipped. No port is
/// probed once another launch holds it, so a probe never races another run's start-up (the
/// previous design's bind probes did).
///
/// The lock files live in the user's own folder (port_lock_folder()): no other user can hold,
/// plant or redirect them; another user's runs are seen by the ports they bind.
class PortReservation {
 public:
  static constexpr int kPortUnit = 16;
  /// Throws std::runtime_error naming the range when no block is free (and the pids of the
  /// processes holding the locks), or when the lock folder is not the user's private folder.
  /// `spread` picks where the search starts (the run id), so concurrent launches rarely try
  /// the same units.
  PortReservation(int count, std::uint64_t spread);
  ~PortReservation();
  PortReservation(const PortReservation&) = delete;
  PortReservation& operator=(const PortReservation&) = delete;
  int first_port() const { return first_port_; }

 private:
  std::vector<int> lock_fds_;
  int first_port_ = 0;
};

/// Default discovery and stall timeouts grow with the number of robots (30 s + 0.5 s per
/// robot), so large runs need no hand-set timeouts.
std::chrono::milliseconds scaled_default_timeout(int robots);

/// How much longer than the silence limit the participant lease is.
inline constexpr std::chrono::milliseconds kLeaseBeyondSilence{500};

/// The participant lease of a run with `robots` robots: the clock's silence limit
/// (scaled_silence_limit) + kLeaseBeyondSilence, so 2 s up to 24 robots (128: 7.2 s). An
/// expired lease drops a peer, and one that was only stalled (a starved process, an overloaded
/// host) is matched again at once: its streams have lost the samples in flight, and its writers
/// come back under new handles. So no lease may expire before the clock has declared a silent
/// robot dead by name ("robot 4 went silent ..."): a stall shorter than the silence limit
/// costs nothing, a longer one ends the run with its true cause (docs/architecture.md, "Topics
/// and QoS").
std::chrono::milliseconds scaled_lease_duration(int robots);

/// How long the clock lets a robot of a run with `robots` robots be silent before it counts as
/// dead: 1.5 s up to 24 robots, then 50 ms more per robot (128: 6.7 s; the lease is half a
/// second longer). 129 processes on two busy cores starved one past 1.5 s (bench_scale at 128
/// robots under a load of 8-10), which is a slow robot, not a dead one.
std::chrono::milliseconds scaled_silence_limit(int robots);

}  // namespace consensus::run
