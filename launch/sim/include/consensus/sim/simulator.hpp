#pragma once
// The in-process reference simulator: every robot's Agent in one process, stepped in lockstep
// and wired exactly as the DDS agents are (each sample delivered to the robot's out-neighbours
// through their delay queues). It is the reference that distributed runs must equal bit for bit.
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "consensus/method/robot_setup.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::sim {

struct SimulationOutcome {
  std::int64_t steps_done = 0;
  std::string failure;  ///< "" when the horizon was reached
};

/// Runs `scenario` and writes robot CSVs and metrics into the existing folder `dir`.
/// What the recording (docs/recording.md) hears of a robot at a CSV row: `used[j]` is the sample
/// of in-edge j (order of RobotSetup::in_edges) used at that step, `lost[j]` whether the sample
/// its base delay made due then was lost (docs/networks.md).
using EdgeRowCallback =
    std::function<void(const method::RobotSetup& robot, std::int64_t step,
                       const std::vector<std::int64_t>& used, const std::vector<bool>& lost)>;

/// Runs `scenario` and writes robot CSVs and metrics into the existing folder `dir`.
/// `progress(k)` is called every `progress_every` steps when given; `on_row(robot_id, row)`
/// with every CSV row as written, without its newline, and `on_edges` at the same rows.
SimulationOutcome simulate(const scenario::Scenario& scenario, const std::string& dir,
                           const std::function<void(std::int64_t)>& progress = {},
                           std::int64_t progress_every = 1000,
                           const std::function<void(int, std::string_view)>& on_row = {},
                           const EdgeRowCallback& on_edges = {});

}  // namespace consensus::sim
