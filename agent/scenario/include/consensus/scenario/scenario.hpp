#pragma once
// A scenario: robots, communication graph with delays, gains, numerics and output options.
// Loaded from YAML with validation that names file, line and field (docs/scenario.md).
#include <Eigen/Core>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "consensus/error/error.hpp"
#include "consensus/method/controller.hpp"
#include "consensus/method/graph.hpp"
#include "consensus/method/robot_setup.hpp"
#include "consensus/method/safeguards.hpp"
#include "consensus/plant/planar_arm.hpp"

namespace consensus::scenario {

/// A scenario file that cannot be used (error::Kind::BadInput). what() is
/// "file:line:column: field: problem".
class ScenarioError : public error::Error {
 public:
  ScenarioError(std::string file, int line, int column, std::string field, std::string problem);
  const std::string& file() const { return context().position.file; }
  int line() const { return context().position.line; }
  const std::string& field() const { return context().position.field; }
  const std::string& problem() const { return detail(); }
};

struct RobotSpec {
  int id = 0;
  std::string host;  ///< machine that runs this robot in a multi-host run ("" = any)
  std::vector<plant::LinkParameters> links;
  Eigen::VectorXd q0, v0, xhat0, vhat0, ahat0;
  method::ControllerGains gains;
  plant::HardwareSettings hardware;  ///< the top-level `hardware` with this robot's overrides
  int dof() const { return int(links.size()); }
};

struct EdgeSpec {
  int from = 0, to = 0;  ///< robot ids: `to` receives from `from`
  double weight = 1.0;
  double delay = 0.0;            ///< T_ij [s]
  std::int64_t delay_steps = 0;  ///< T_ij / h, exact
  method::NetworkSpec network;   ///< graph.network with edges[].network over it
};

struct OutputSpec {
  std::int64_t every = 1;               ///< write one CSV row every this many steps (and the last)
  std::vector<double> checkpoints;      ///< times at which the summary reports the spread
  double convergence_tolerance = 1e-6;  ///< spread below which the run counts as converged
  bool mcap = true;                     ///< also write run.mcap (docs/recording.md)
  bool network_trace = false;           ///< write network.csv (docs/networks.md)
};

/// Secure runs (docs/security.md): DDS Security with permissions that follow the graph.
struct SecuritySpec {
  bool enabled = false;
  /// A prepared security folder (consensus-security init); "" = the launcher creates one per
  /// run. Relative paths are relative to the working directory.
  std::string dir;
};

struct HostSpec {
  std::string name;
  std::string address;  ///< unicast address of that machine for DDS discovery
  /// OpenSSH destination (`user@host` or a ssh_config alias) the launcher starts this host's
  /// part through; "" = started by hand (docs/architecture.md, "Several machines").
  std::string ssh;
  std::string prefix;  ///< consensus's install prefix there; "" = the launcher's own
};

struct Scenario {
  std::string name;
  std::string description;
  std::string source_file;  ///< path it was loaded from ("<string>" otherwise)
  std::string source_text;  ///< the YAML exactly as loaded (recorded with every run)

  double step = 0.0;       ///< h [s] (required)
  std::int64_t steps = 0;  ///< number of steps K; horizon = K h
  double horizon() const { return double(steps) * step; }
  double gravity = 0.0;  ///< [m/s^2] along -y; 0 = planar arms in a horizontal plane
  method::RetractionSettings retraction;
  method::ControlSettings control;
  std::vector<RobotSpec> robots;   ///< in file order
  std::vector<EdgeSpec> edges;     ///< sorted by (to, from)
  std::uint64_t network_seed = 1;  ///< seed of every edge's network stream
  std::string network_replay;      ///< graph.network.trace: the run folder replayed, or ""
  /// Whether some edge has a network model (jitter, variation, loss or a replay).
  bool has_network_model() const;
  OutputSpec output;
  std::vector<HostSpec> hosts;  ///< optional, for multi-host runs
  std::string clock_host;       ///< host that runs the clock
  SecuritySpec security;

  /// Index into robots of robot `id`; throws std::out_of_range.
  int robot_index(int id) const;
  /// Edges into robot `id`, ascending sender id.
  std::vector<EdgeSpec> in_edges(int id) const;
  /// The communication graph over robot indices (node i = robots[i]).
  method::Digraph graph() const;
};

/// Robot `id` resolved once into what it runs with (model, true parameters, gains, initial
/// state, in-edges, step, retraction). Throws std::out_of_range for an id not in the scenario.
method::RobotSetup resolve_robot(const Scenario& scenario, int id);
/// Every robot of the scenario, in file order.
std::vector<method::RobotSetup> resolve_robots(const Scenario& scenario);

/// Most steps of a run (time.horizon / time.step) and of any delay, unless raised with
/// --max-steps: 1e8 steps already take hours to days and write tens of GB of CSV per robot, so
/// more is usually a typo (a step of 1e-12 s, a horizon of 1e12 s); bounded counts also keep
/// every step index and wall-time limit far from overflow.
inline constexpr std::int64_t kDefaultMaxSteps = 100'000'000;
/// The largest --max-steps accepted: step indices and their products stay inside int64.
inline constexpr std::int64_t kLargestMaxSteps = 1'000'000'000'000;

/// Loads and validates a scenario. Throws ScenarioError.
Scenario load_scenario_file(const std::string& path, std::int64_t max_steps = kDefaultMaxSteps);
Scenario load_scenario_string(const std::string& yaml, const std::string& name = "<string>",
                              std::int64_t max_steps = kDefaultMaxSteps);

/// FNV-1a 64-bit hash of the scenario text, as 16 hex digits (recorded with every run and used
/// by distributed peers to refuse a different scenario).
std::string scenario_hash(const Scenario& scenario);

}  // namespace consensus::scenario
