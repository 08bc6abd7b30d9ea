#pragma once
// Discovery that follows the communication graph (issue 13). Every process of a run has a fixed
// Cyclone participant index (the clock 0, the robot at scenario position p index p + 1) and its
// own config whose unicast peers are exactly the participants it must match: an agent its in-
// and out-neighbours and the clock, the clock every agent. Without multicast Cyclone discovers
// only those, so start-up no longer costs SPDP and SEDP between all pairs of processes.
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "consensus/dds/config.hpp"
#include "consensus/runtime/runtime.hpp"
#include "consensus/scenario.hpp"

namespace consensus::runtime {

/// Where a run's fixed participant indices lie: the clock has index `base`, the robot at scenario
/// position p index base + p + 1, all in DDS domain `domain`.
struct ParticipantIndices {
  std::uint32_t domain = 0;
  int base = 0;
};
int clock_participant_index(const ParticipantIndices& indices);
int robot_participant_index(const Scenario& scenario, int id, const ParticipantIndices& indices);

/// The participants the clock (`robot_id` 0) or robot `robot_id` must discover. Their address
/// is `local_address` for a local run, their host's address for a multi-host run.
std::vector<dds::DiscoveryPeer> discovery_peers(const Scenario& scenario, int robot_id,
                                                const ParticipantIndices& indices, bool multi_host,
                                                const std::string& local_address = "127.0.0.1");

/// A local run's indices: starting from `domain` (and the next ones, wrapping after
/// `domain_spread`) and a base derived from the run id, the first whose unicast ports
/// (discovery and data of every index) lie outside this host's ephemeral port range (where any
/// socket may take them at random) and are free now. The run-id base keeps two runs started at
/// the same moment in one domain apart (they both see the ports free). {domain, 0} if none.
/// Whether nothing holds UDP `port` on 127.0.0.1 (or on every address) right now.
bool udp_port_free(int port);

/// Serialises, between the local launches of one machine, the time from choosing fixed DDS
/// ports to holding them: without it two launches started at the same moment can both find
/// the same ports free. Held from before local_participant_indices until the run's processes
/// have bound their ports (await_ports_bound), at most `timeout`; a lock that cannot be had in
/// that time is gone on (the processes then name taken ports themselves).
class PortChoiceLock {
 public:
  explicit PortChoiceLock(std::chrono::milliseconds timeout);
  ~PortChoiceLock();
  PortChoiceLock(const PortChoiceLock&) = delete;
  PortChoiceLock& operator=(const PortChoiceLock&) = delete;

 private:
  int fd_ = -1;
};

/// Waits until every discovery port of `processes` participants from `indices` is taken (by
/// the run's own processes), at most `timeout`.
void await_ports_bound(const ParticipantIndices& indices, int processes,
                       std::chrono::milliseconds timeout);

ParticipantIndices local_participant_indices(std::uint32_t domain, std::uint64_t run_id,
                                             int processes, std::uint32_t domain_spread);

/// Default discovery and stall timeouts grow with the number of robots (30 s + 0.5 s per
/// robot), so large runs need no hand-set timeouts.
std::chrono::milliseconds scaled_default_timeout(int robots);

/// The participant lease of a run with `robots` robots: 1 s up to 24 robots, then 50 ms more per
/// robot (64 robots: 3 s). Starting 65 processes on two cores starves Cyclone's lease renewal
/// for more than a second; an expired lease drops a peer and matches its writers again under a
/// new handle, which the agents rightly refuse as a second writer.
std::chrono::milliseconds scaled_lease_duration(int robots);

}  // namespace consensus::runtime
