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

inline constexpr int kClockParticipantIndex = 0;
/// The fixed participant index of robot `id`: its position in the scenario + 1.
int robot_participant_index(const Scenario& scenario, int id);

/// The participants the clock (`robot_id` 0) or robot `robot_id` must discover. Their address
/// is `local_address` for a local run, their host's address for a multi-host run.
std::vector<dds::DiscoveryPeer> discovery_peers(const Scenario& scenario, int robot_id,
                                                bool multi_host,
                                                const std::string& local_address = "127.0.0.1");

/// True if nothing on this host holds the unicast ports (discovery and data) of participant
/// indices 0..processes-1 in `domain`: a local run's fixed indices are free to take.
bool participant_ports_free(std::uint32_t domain, int processes);

/// Default discovery and stall timeouts grow with the number of robots (30 s + 0.5 s per
/// robot), so large runs need no hand-set timeouts.
std::chrono::milliseconds scaled_default_timeout(int robots);

}  // namespace consensus::runtime
