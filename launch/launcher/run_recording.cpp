#include "run_recording.hpp"

#include <algorithm>
#include <filesystem>

#include "consensus/run/run_output.hpp"

using consensus::method::RobotSetup;
using consensus::scenario::resolve_robots;
using consensus::scenario::Scenario;

namespace consensus::launcher {

using run::robot_csv_name;

namespace {
/// A live recording writes its open chunk at least this often, so a launcher killed with
/// SIGKILL leaves a run.mcap that is this far behind its CSVs at most.
constexpr auto kChunkAge = std::chrono::seconds(2);
}  // namespace

LaunchRecording::LaunchRecording(const Scenario& scenario, const std::string& dir,
                                 const std::vector<int>& robots, recording::RunInfo info,
                                 recording::LiveSink* live)
    : scenario_(scenario), last_flush_(std::chrono::steady_clock::now()) {
  const std::string path =
      scenario.output.mcap ? (std::filesystem::path(dir) / "run.mcap").string() : "";
  // The CSVs followed here do not say what a network model did to each sample: such a run's
  // /edge channels stay empty rather than claim the constant delay (docs/recording.md).
  info.constant_edge_delays = !scenario.has_network_model();
  recorder_ = std::make_unique<recording::RunRecorder>(scenario, std::move(info), path, live);
  for (const RobotSetup& robot : resolve_robots(scenario)) {
    if (std::find(robots.begin(), robots.end(), robot.id) == robots.end()) continue;
    followers_.push_back(
        {robot.id, std::make_unique<recording::CsvFollower>(
                       (std::filesystem::path(dir) / robot_csv_name(robot.id)).string())});
  }
}

LaunchRecording::~LaunchRecording() = default;

void LaunchRecording::start(const std::string& what) {
  recorder_->log(0.0, recording::LogLevel::Info, "start: " + what);
}

void LaunchRecording::poll() {
  if (finished_) return;
  for (Follower& f : followers_)
    f.csv->poll([&](std::string_view row) { recorder_->robot_row(f.id, row); });
  if (!ready_ && std::all_of(followers_.begin(), followers_.end(),
                             [](const Follower& f) { return f.csv->rows_read() > 0; })) {
    ready_ = true;
    recorder_->log(recorder_->time_reached(), recording::LogLevel::Info,
                   "ready: every robot is stepping");
  }
  const auto now = std::chrono::steady_clock::now();
  if (now - last_flush_ >= kChunkAge) {
    recorder_->flush();
    last_flush_ = now;
  }
}

void LaunchRecording::finish(const std::string& failure) {
  if (finished_) return;
  poll();
  finished_ = true;
  const double t = recorder_->time_reached();
  using recording::LogLevel;
  if (!failure.empty()) recorder_->log(t, LogLevel::Error, "fault: " + failure);
  recorder_->log(t, failure.empty() ? LogLevel::Info : LogLevel::Error,
                 failure.empty() ? "stop: horizon reached" : "stop: run failed");
  recorder_->finish();
}

}  // namespace consensus::launcher
