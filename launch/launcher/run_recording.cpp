#include "run_recording.hpp"

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>

#include "consensus/recording/mcap_reader.hpp"
#include "consensus/run/network_output.hpp"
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
                                 recording::LiveSink* live, const std::string& mcap_name)
    : scenario_(scenario), last_flush_(std::chrono::steady_clock::now()) {
  const std::string path =
      scenario.output.mcap ? (std::filesystem::path(dir) / mcap_name).string() : "";
  // With a network model, and in real time, each agent writes what its in-edges did at its
  // CSV rows, followed here; otherwise each edge's constant delay is recorded at its sender's
  // rows.
  const bool realtime = info.log_clock == recording::LogClock::Wall;
  realtime_ = realtime;
  const bool edge_rows = scenario.has_network_model() || realtime;
  info.constant_edge_delays = !edge_rows;
  recorder_ = std::make_unique<recording::RunRecorder>(scenario, std::move(info), path, live);
  for (const RobotSetup& robot : resolve_robots(scenario)) {
    if (std::find(robots.begin(), robots.end(), robot.id) == robots.end()) continue;
    Follower f;
    f.id = robot.id;
    f.csv = std::make_unique<recording::CsvFollower>(
        (std::filesystem::path(dir) / robot_csv_name(robot.id)).string());
    const std::string edges = run::robot_edge_rows_file(scenario, robot.id, realtime);
    if (edge_rows && !edges.empty())
      f.edges =
          std::make_unique<recording::CsvFollower>((std::filesystem::path(dir) / edges).string());
    followers_.push_back(std::move(f));
  }
}

LaunchRecording::~LaunchRecording() = default;

void LaunchRecording::start(const std::string& what) {
  recorder_->log(0.0, recording::LogLevel::Info, "start: " + what);
}

void LaunchRecording::poll() {
  if (finished_) return;
  for (Follower& f : followers_) {
    f.csv->poll([&](std::string_view row) { recorder_->robot_row(f.id, row); });
    if (f.edges) f.edges->poll([&](std::string_view row) { edge_row(f, row); });
  }
  if (!ready_ && !rebuilding_ &&
      std::all_of(followers_.begin(), followers_.end(),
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

void LaunchRecording::edge_row(const Follower& f, std::string_view row) {
  // step, from, to, used, delay, lost (kNetworkTraceHeader), and in real time the latency [ns]
  // (kLatencyColumn: empty where none was measured)
  std::int64_t cells[7] = {};
  const char* at = row.data();
  const char* end = row.data() + row.size();
  const int columns = realtime_ ? 7 : 6;
  bool latency = false;
  for (int c = 0; c < columns; ++c) {
    const bool last = c + 1 == columns;
    if (c == 6 && at == end) break;  // no latency measured
    const auto [next, error] = std::from_chars(at, end, cells[c]);
    if (error != std::errc() || (last ? next != end : next == end || *next != ','))
      throw std::runtime_error("robot " + std::to_string(f.id) + "'s edge rows: column " +
                               std::to_string(c + 1) + " of '" + std::string(row) +
                               "' is not a whole number");
    latency = c == 6;
    at = next + 1;
  }
  if (cells[2] != f.id)
    throw std::runtime_error("robot " + std::to_string(f.id) + "'s edge rows: a row of robot " +
                             std::to_string(cells[2]) + ": '" + std::string(row) + "'");
  if (!run::is_output_step(scenario_, cells[0])) return;  // network.csv has every step
  recorder_->edge_step(recorder_->edge_index(int(cells[1]), f.id), cells[0], cells[4],
                       cells[5] != 0,
                       latency ? std::optional<std::int64_t>(cells[6]) : std::nullopt);
}

void LaunchRecording::rebuild(const Scenario& scenario, const std::string& dir) {
  namespace fs = std::filesystem;
  const fs::path file = fs::path(dir) / "run.mcap";
  if (!scenario.output.mcap || !fs::exists(file)) return;
  const recording::RecordedFile old = recording::read_recorded_file(file.string(), {"/log"});
  const auto found = old.metadata.find("consensus.run");
  if (found == old.metadata.end())
    throw std::runtime_error(file.string() + " has no consensus.run metadata");
  const auto& m = found->second;
  auto value = [&](const std::string& key) {
    const auto v = m.find(key);
    if (v == m.end()) throw std::runtime_error(file.string() + ": its metadata has no " + key);
    return v->second;
  };
  recording::RunInfo info;
  info.writer = value("writer");
  info.command_line = value("command_line");
  info.hosts = nlohmann::json::parse(value("hosts")).get<std::vector<std::string>>();
  info.log_clock = value("log_clock").rfind("wall", 0) == 0 ? recording::LogClock::Wall
                                                            : recording::LogClock::Simulated;
  info.wall_start_ns = std::stoull(value("time_origin_ns"));
  std::vector<int> ids;
  for (const RobotSetup& robot : resolve_robots(scenario)) ids.push_back(robot.id);
  const std::string rebuilt = "run.mcap.rebuilt";
  {
    LaunchRecording recording(scenario, dir, ids, info, nullptr, rebuilt);
    recording.rebuilding_ = true;
    bool ready = false;
    for (const recording::RecordedMessage& event : old.messages) {
      recording.recorder_->log_recorded(event.log_time, event.data);
      ready = ready || event.data.find("\"message\":\"ready:") != std::string::npos;
    }
    recording.poll();
    // The clock host never saw the other hosts' rows: every robot stepped from its first row.
    if (!ready && std::all_of(recording.followers_.begin(), recording.followers_.end(),
                              [](const Follower& f) { return f.csv->rows_read() > 0; }))
      recording.recorder_->log(0.0, recording::LogLevel::Info, "ready: every robot is stepping");
    recording.finished_ = true;
    recording.recorder_->finish();
  }
  fs::rename(fs::path(dir) / rebuilt, file);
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
