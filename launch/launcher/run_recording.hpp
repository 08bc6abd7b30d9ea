#pragma once
// The launcher's side of run.mcap (docs/recording.md): it follows the CSVs its agents write
// (flushed as they go, so what a killed agent reached is there), records them with the run's
// events as it supervises, and feeds the live view when one is asked for.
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
                  recording::LiveSink* live);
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
  };
  const scenario::Scenario& scenario_;
  std::unique_ptr<recording::RunRecorder> recorder_;
  std::vector<Follower> followers_;
  bool ready_ = false, finished_ = false;
  std::chrono::steady_clock::time_point last_flush_;
};

}  // namespace consensus::launcher
