#pragma once
// The launcher's side of run.mcap (docs/recording.md): it follows the CSVs its agents write
// (flushed as they go, so what a killed agent reached is there), and with a network model or in
// real time each agent's rows of what its in-edges did (network_output.hpp), records them with the
// run's events as it supervises, and feeds the live view when one is asked for. After a run over
// ssh hosts it rebuilds run.mcap from every host's gathered files.
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "consensus/recording/csv_follower.hpp"
#include "consensus/recording/run_recorder.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::launcher {

class LaunchRecording {
 public:
  /// Records into `dir`/run.mcap when the scenario asks for it (output.mcap) and feeds `live`
  /// (may be null); `robots` are the ids whose CSVs appear in `dir`.
  LaunchRecording(const scenario::Scenario& scenario, const std::string& dir,
                  const std::vector<int>& robots, recording::RunInfo info,
                  recording::LiveSink* live, const std::string& mcap_name = "run.mcap");
  /// A run over hosts that do not share the run folder: once every host's files are gathered
  /// into `dir`, rebuilds `dir`/run.mcap (which the clock host's launcher wrote with the robots
  /// it saw) from every robot's CSV and edge rows, with that file's metadata and /log events.
  /// Nothing without a run.mcap; throws std::runtime_error naming the problem (the old file
  /// then stays).
  static void rebuild(const scenario::Scenario& scenario, const std::string& dir);
  ~LaunchRecording();
  const std::vector<recording::ChannelSpec>& channels() const { return recorder_->channels(); }
  void set_live(recording::LiveSink* live) { recorder_->set_live(live); }
  /// The run's start event, then the rows appended since the last poll.
  void start(const std::string& what);
  void poll();
  /// The last rows, the fault (if any) and the stop event; closes run.mcap with its summary.
  void finish(const std::string& failure);

 private:
  struct Follower {
    int id = 0;
    std::unique_ptr<recording::CsvFollower> csv;
    std::unique_ptr<recording::CsvFollower> edges;  ///< its in-edges' rows, null if none
  };
  /// One row of robot_<id>_edges.csv or robot_<id>_network.csv: its /edge message at the
  /// receiver's CSV rows, as consensus-sim records it.
  void edge_row(const Follower& f, std::string_view row);
  const scenario::Scenario& scenario_;
  std::unique_ptr<recording::RunRecorder> recorder_;
  std::vector<Follower> followers_;
  bool realtime_ = false;    ///< the edge rows carry the measured latency
  bool rebuilding_ = false;  ///< rebuild(): the events are the first recording's
  bool ready_ = false, finished_ = false;
  std::chrono::steady_clock::time_point last_flush_;
};

}  // namespace consensus::launcher
