#pragma once
// What the network did on each edge of a run (docs/networks.md): per robot, the usage figures of
// its in-edges (robot_<id>_network.json, gathered into summary.json's `edges`) and, with
// output.network_trace, the per-step trace of its in-edges (robot_<id>_network.csv, merged into
// the run's network.csv once every robot is done). consensus-sim and every consensus-agent write
// them the same way, so a distributed run's files equal the simulator's byte for byte.
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::run {

/// "robot_<id>_network.json" and "robot_<id>_network.csv".
std::string robot_network_name(int robot_id);
std::string robot_network_trace_name(int robot_id);
/// "robot_<id>_edges.csv": robot_<id>_network.csv's rows at the robot's CSV rows only, what
/// the launcher's run.mcap records of a network model or of a real-time run's network
/// (docs/recording.md) when output.network_trace is off. Removed when the run is summarized.
std::string robot_edge_rows_name(int robot_id);
/// The file of robot `robot_id`'s in-edge rows that an agent of `scenario` writes in its run
/// folder: robot_<id>_network.csv with output.network_trace, otherwise robot_<id>_edges.csv
/// when the scenario has a network model or the run is `realtime` (its network is what
/// happened), otherwise none (""); none for a robot without in-edges.
std::string robot_edge_rows_file(const scenario::Scenario& scenario, int robot_id,
                                 bool realtime = false);

/// robot `robot`'s in-edge figures: from, to, samples, lost, delay_min/mean/max [s] of the
/// sample ages the controller used.
void write_edge_usage(const std::string& dir, const method::RobotSetup& robot,
                      const std::vector<method::EdgeUsage>& usage);

/// Header of network.csv and of each robot's part.
inline constexpr const char* kNetworkTraceHeader = "step,from,to,used,delay,lost";
/// The column a real-time run adds to those rows (docs/recording.md, "Edges"): the one-way
/// latency [ns] measured of the sample used, empty where none was measured.
inline constexpr const char* kLatencyColumn = "latency_ns";
/// A latency that was not measured (the sender did not stamp its sample).
inline constexpr std::int64_t kNoLatency = INT64_MIN;

/// One robot's part of the network trace: after every step (and the final record), one row per
/// in-edge: step, from, to, the sample used (below 0: the initial history), its age in steps,
/// and 1 if the sample its base delay made due was lost; with `latency`, the kLatencyColumn too.
/// Errors throw std::runtime_error.
class NetworkTraceWriter {
 public:
  /// With `rows_of`, only the steps of its robot CSV rows are written (is_output_step), and
  /// they reach the file as the CSV's rows do (every 64), for the launcher to follow;
  /// `rows_of` must outlive the writer.
  NetworkTraceWriter(const std::string& path, const method::RobotSetup& robot,
                     const scenario::Scenario* rows_of = nullptr, bool latency = false);
  ~NetworkTraceWriter();
  NetworkTraceWriter(const NetworkTraceWriter&) = delete;
  NetworkTraceWriter& operator=(const NetworkTraceWriter&) = delete;
  /// The rows of `step`, read off `agent` right after it computed or recorded that step;
  /// `latency_ns` (per in-edge, kNoLatency: none; null: none at all) fills kLatencyColumn.
  void write(std::int64_t step, const method::Agent& agent,
             const std::vector<std::int64_t>* latency_ns = nullptr);
  void close();

 private:
  void flush();
  std::string path_;
  int to_;
  std::vector<int> from_;
  int fd_ = -1;
  std::string buffer_;
  const scenario::Scenario* rows_of_ = nullptr;
  bool latency_ = false;
  std::int64_t rows_ = 0;
};

/// The writer of robot_edge_rows_file() for an agent of `scenario` in `dir`; null if none. A
/// `realtime` one writes kLatencyColumn.
std::unique_ptr<NetworkTraceWriter> make_edge_rows_writer(const scenario::Scenario& scenario,
                                                          const std::string& dir,
                                                          const method::RobotSetup& robot,
                                                          bool realtime = false);

/// An upper bound of these files' size [bytes] (run_size_bound adds it): the edge figures, and
/// with output.network_trace the robots' parts and network.csv, which coexist while merging.
std::uintmax_t network_output_bound(const scenario::Scenario& scenario);

/// Merges the robots' parts into `dir`/network.csv (rows by step, then receiver, then sender)
/// and removes the parts; the parts share one header (with kLatencyColumn or without). Throws
/// std::runtime_error naming a missing or broken part.
void merge_network_trace(const std::string& dir, const scenario::Scenario& scenario);

/// Removes the robots' robot_<id>_edges.csv from `dir` (those present).
void remove_edge_rows(const std::string& dir, const scenario::Scenario& scenario);

}  // namespace consensus::run
