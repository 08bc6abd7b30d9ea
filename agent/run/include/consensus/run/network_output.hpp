#pragma once
// What the network did on each edge of a run (docs/networks.md): per robot, the usage figures of
// its in-edges (robot_<id>_network.json, gathered into summary.json's `edges`) and, with
// output.network_trace, the per-step trace of its in-edges (robot_<id>_network.csv, merged into
// the run's network.csv once every robot is done). consensus-sim and every consensus-agent write
// them the same way, so a distributed run's files equal the simulator's byte for byte.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::run {

/// "robot_<id>_network.json" and "robot_<id>_network.csv".
std::string robot_network_name(int robot_id);
std::string robot_network_trace_name(int robot_id);

/// robot `robot`'s in-edge figures: from, to, samples, lost, delay_min/mean/max [s] of the
/// sample ages the controller used.
void write_edge_usage(const std::string& dir, const method::RobotSetup& robot,
                      const std::vector<method::EdgeUsage>& usage);

/// Header of network.csv and of each robot's part.
inline constexpr const char* kNetworkTraceHeader = "step,from,to,used,delay,lost";

/// One robot's part of the network trace: after every step (and the final record), one row per
/// in-edge: step, from, to, the sample used (below 0: the initial history), its age in steps,
/// and 1 if the sample its base delay made due was lost. Errors throw std::runtime_error.
class NetworkTraceWriter {
 public:
  NetworkTraceWriter(const std::string& path, const method::RobotSetup& robot);
  ~NetworkTraceWriter();
  NetworkTraceWriter(const NetworkTraceWriter&) = delete;
  NetworkTraceWriter& operator=(const NetworkTraceWriter&) = delete;
  /// The rows of `step`, read off `agent` right after it computed or recorded that step.
  void write(std::int64_t step, const method::Agent& agent);
  void close();

 private:
  void flush();
  std::string path_;
  int to_;
  std::vector<int> from_;
  int fd_ = -1;
  std::string buffer_;
};

/// An upper bound of these files' size [bytes] (run_size_bound adds it): the edge figures, and
/// with output.network_trace the robots' parts and network.csv, which coexist while merging.
std::uintmax_t network_output_bound(const scenario::Scenario& scenario);

/// Merges the robots' parts into `dir`/network.csv (rows by step, then receiver, then sender)
/// and removes the parts. Throws std::runtime_error naming a missing or broken part.
void merge_network_trace(const std::string& dir, const scenario::Scenario& scenario);

}  // namespace consensus::run
