#pragma once
// A run as MCAP channels (docs/recording.md): per robot its state, per edge what the network
// did, the spread, the run's events as log messages and one metadata record. The same messages
// go to run.mcap and to a live sink (the Foxglove WebSocket server of consensus-launch --live),
// so the file and the live view show the same channels with the same schemas and times.
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/recording/mcap_writer.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::recording {

/// Log time of a message: simulated time in lockstep, wall time in real time.
enum class LogClock { Simulated, Wall };

/// One channel: JSON messages described by a JSON Schema. `id` is the MCAP channel id and the
/// live view's channel id.
struct ChannelSpec {
  std::uint16_t id = 0;
  std::string topic, schema_name, schema;
};

/// Receives every message as it is recorded (the live view). Called from the recording thread;
/// an implementation must never block it.
class LiveSink {
 public:
  virtual ~LiveSink() = default;
  virtual void publish(const ChannelSpec& channel, std::uint64_t log_time,
                       std::string_view json) = 0;
  /// The time every robot has reached (the lockstep clock), in log-time nanoseconds.
  virtual void time(std::uint64_t log_time) = 0;
};

/// Levels of foxglove.Log.
enum class LogLevel : int { Debug = 1, Info = 2, Warning = 3, Error = 4, Fatal = 5 };

struct RunInfo {
  LogClock log_clock = LogClock::Simulated;
  std::uint64_t wall_start_ns = 0;  ///< Wall: log time = this + t [ns since the Unix epoch]
  std::string writer;               ///< "consensus-sim", "consensus-launch"
  std::string command_line;
  std::vector<std::string> hosts;  ///< where the run's processes ran, e.g. {"localhost"}
  /// Record each edge's constant delay at every row of its sender (lockstep without a network
  /// model); false: the writer reports per-row figures (edge_step()).
  bool constant_edge_delays = true;
};

class RunRecorder {
 public:
  /// Writes `mcap_path` (none if "") and feeds `live` (may be null).
  RunRecorder(const scenario::Scenario& scenario, RunInfo info, const std::string& mcap_path,
              LiveSink* live = nullptr, McapOptions options = {});
  ~RunRecorder();
  RunRecorder(const RunRecorder&) = delete;
  RunRecorder& operator=(const RunRecorder&) = delete;

  const std::vector<ChannelSpec>& channels() const { return channels_; }
  /// Feeds `live` (null: nothing) from now on, e.g. a server made from channels().
  void set_live(LiveSink* live) { live_ = live; }
  const RunInfo& info() const { return info_; }

  /// One CSV row of robot `robot_id` as RobotCsvWriter wrote it, without its newline
  /// (robot_csv_header's columns: t, q, qdot, vhat, tau, ahat). Its numbers go into the JSON
  /// as they are, the shortest text of each double, so file and CSV hold the same values and
  /// nothing is formatted twice. Once every robot has given its row r, /consensus gets the
  /// spread of row r. A malformed row throws std::invalid_argument naming robot and column.
  void robot_row(int robot_id, std::string_view csv_row);
  /// The index of edge from -> to for edge_step(); throws std::invalid_argument if none.
  std::size_t edge_index(int from, int to) const;
  /// What edge `edge` did at its receiver's CSV row of step `step` (a network model's or a
  /// real-time run's figures, docs/networks.md): the sample used was `age` steps old, and `lost`
  /// says whether the sample due then was lost. The message has t = step x the scenario's step and
  /// applied_delay = age x step; each step's and each age's text is made once: a row's edges share
  /// its step, and ages repeat. In real time `latency_ns` is the one-way latency measured of the
  /// sample used (measured_latency = latency_ns / 1e9 s).
  void edge_step(std::size_t edge, std::int64_t step, std::int64_t age, bool lost,
                 std::optional<std::int64_t> latency_ns = std::nullopt);
  /// A run event at run time t [s] (start, ready, a fault, stop).
  void log(double t, LogLevel level, const std::string& message);
  /// A /log message as an earlier recording of this run has it (log time [ns], its JSON): a
  /// file rebuilt from the run's files keeps the events its first writer saw.
  void log_recorded(std::uint64_t log_time, std::string_view json);
  /// The latest time every robot has reached [s] (0 before the first complete row).
  double time_reached() const { return time_reached_; }
  /// Writes the open chunk (a live recording stays close to the run).
  void flush();
  /// Closes run.mcap with its summary. Without it the file ends at its last complete chunk.
  void finish();
  std::uint64_t bytes_written() const { return mcap_ ? mcap_->bytes_written() : 0; }

 private:
  struct Robot {
    int id = 0;
    int dof = 0, parameters = 0;
    std::uint16_t channel = 0;
    std::vector<std::size_t> out_edges;   ///< indexes into edges_
    std::vector<std::size_t> in_edges;    ///< indexes into edges_
    std::vector<std::string_view> cells;  ///< the columns of the row being recorded
    /// The JSON text before each column ({"t": before t, ,"q":[ before q1, ...), and the end.
    std::vector<std::string> prefixes;
    std::string suffix;
    std::size_t markup = 0;                ///< their total length
    std::vector<std::size_t> cell_starts;  ///< t and q: where each starts in the row
    std::deque<std::pair<double, std::vector<double>>> pending;  ///< (t, q) not yet in a spread
  };
  struct Edge {
    int from = 0, to = 0;
    std::string delay_text;  ///< ,"applied_delay":<delay>,"lost":false}
    std::uint16_t channel = 0;
  };
  std::uint64_t log_time(double t) const;
  void emit(std::uint16_t channel, double t, std::string_view json);
  void complete_rows();
  /// The row's JSON in one pass over it, for rows of finite numbers only; false otherwise.
  bool row_json(Robot& robot, std::string_view row);
  const scenario::Scenario& scenario_;
  RunInfo info_;
  std::unique_ptr<McapWriter> mcap_;
  LiveSink* live_ = nullptr;
  std::vector<ChannelSpec> channels_;
  std::vector<Robot> robots_;
  std::vector<Edge> edges_;
  std::uint16_t consensus_channel_ = 0, log_channel_ = 0;
  double time_reached_ = 0.0;
  std::string json_;  ///< reused message buffer
  /// edge_step()'s texts: of the last step's t, and of each age's delay (index: age in steps).
  std::int64_t step_text_of_ = -1;
  std::string step_text_;
  std::vector<std::string> age_texts_;
};

}  // namespace consensus::recording
