#pragma once
// The run folder: one CSV per robot, one metrics file per robot, the scenario as run, run
// metadata and a machine-readable summary. Written the same way by consensus-sim and by each
// consensus-agent process, so a distributed run can be compared byte for byte.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/plant/link_protocol.hpp"
#include "consensus/run/run_target.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::run {

/// write(2) until everything is out; a short write is retried, so the error thrown (EFBIG,
/// ENOSPC, EIO) is the one of the byte that could not be written, with the path.
void write_all(int fd, const char* data, std::size_t size, const std::string& path);

/// "robot_<id>.csv" and "robot_<id>.json".
std::string robot_csv_name(int robot_id);
std::string robot_metrics_name(int robot_id);
/// "robot_<id>_link.json": a link robot's packet counters, written by its consensus-robot.
std::string robot_link_name(int robot_id);

/// Header of a robot CSV: t, q1..qn, qdot1..qdotn, vhat1..vhatn, tau1..taun, ahat1..ahatp.
std::string robot_csv_header(int dof, int num_parameters);

/// argv joined by single spaces, as run.json records it.
std::string join_command_line(int argc, const char* const* argv);

/// `path` without trailing '/' (a lone "/" stays): "runs/x/" and "runs/x" name one folder.
std::string strip_trailing_slashes(std::string path);

/// Consensus spread: the largest, over the dof joints, of max - min of joint k over the
/// `robots` robots, where q(i, k) is joint k of robot i. 0 without robots.
template <class Position>
double spread(std::size_t robots, std::size_t dof, Position q) {
  double result = 0.0;
  for (std::size_t k = 0; k < dof; ++k) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t i = 0; i < robots; ++i) {
      const double value = q(i, k);
      lo = std::min(lo, value);
      hi = std::max(hi, value);
    }
    result = std::max(result, hi - lo);
  }
  return result;
}

/// Shortest decimal text that reads back to exactly the same double.
std::string format_double(double value);

/// Writes one robot's CSV: the header, then one row per record. Rows are written in full
/// lines so a reader never sees half a row, and flushed so a killed run keeps what it reached.
/// Every write is checked: a failure throws std::runtime_error("cannot write PATH: <errno
/// text>"), e.g. "File too large" or "No space left on device".
class RobotCsvWriter {
 public:
  /// Creates `path` with the header of `robot`'s columns.
  RobotCsvWriter(const std::string& path, const method::RobotSetup& robot);
  ~RobotCsvWriter();
  RobotCsvWriter(const RobotCsvWriter&) = delete;
  RobotCsvWriter& operator=(const RobotCsvWriter&) = delete;
  void write(const method::AgentRecord& record);
  /// Writes what is buffered and closes the file, checking both; throws std::runtime_error.
  void close();
  std::int64_t rows() const { return rows_; }
  /// The last row written, without its newline (what run.mcap records, docs/recording.md).
  std::string_view last_row() const {
    return std::string_view(line_).substr(0, line_.empty() ? 0 : line_.size() - 1);
  }

 private:
  void flush();
  std::string path_;
  int fd_ = -1;
  std::string buffer_;  ///< whole rows not yet written
  std::string line_;
  std::int64_t rows_ = 0;
};

/// Writes `text` to `path` (created or truncated), checking every write and the close; throws
/// std::runtime_error("cannot write PATH: <errno text>").
void write_text_file(const std::string& path, const std::string& text);

/// Rows of a complete robot CSV: steps 0, every, 2 every, ... below the last step, and the last.
std::int64_t expected_csv_rows(const scenario::Scenario& scenario);

/// "" if robot `robot_id`'s files in `dir` are those of a completed run: robot_<id>.json reads
/// as JSON with status "completed" and steps_done = the scenario's steps, and robot_<id>.csv
/// has its header and expected_csv_rows() whole rows. Otherwise what is wrong, naming the file.
std::string check_robot_files(const std::string& dir, const scenario::Scenario& scenario,
                              int robot_id);

/// Whether the record at step k is written: every output.every steps, and the last step.
bool is_output_step(const scenario::Scenario& scenario, std::int64_t k);

/// One robot's metrics (and its true parameters, for plots) as robot_<id>.json.
/// The agent's side of a link robot: what it received from the robot side, and what it sent.
struct LinkReport {
  std::string address;  ///< the robot side, "IP:PORT"
  plant::LinkCounters counters;
  std::uint64_t commands_sent = 0;
  std::uint64_t retransmissions = 0;
  /// The states this agent refused, by sender and reason, in words (LinkGuard::warnings).
  std::vector<std::string> warnings;
};

/// p50 / p99 / max of a timing series [s], and how many values it has.
struct TimingFigures {
  double p50 = 0.0, p99 = 0.0, max = 0.0;
  std::int64_t count = 0;
};

/// A real-time agent's loop figures (docs/hardware.md, "Real-time mode").
struct RealtimeReport {
  std::string pacing;  ///< "host clock" or "robot state stream"
  std::string host;    ///< the host settings granted, e.g. "SCHED_FIFO, memory locked"
  std::int64_t cycles = 0, deadline_misses = 0;
  TimingFigures jitter, wake_latency;
  struct Edge {
    int from = 0;
    std::int64_t delay_steps = 0;
    std::int64_t late_samples = 0;
    TimingFigures latency;  ///< one-way: the sender's write to this agent's receive thread
  };
  std::vector<Edge> edges;
  /// What the loop's instants (start, deadlines, send and receive stamps) are on
  /// (docs/hardware.md, "Several hosts"): the clock host's CLOCK_MONOTONIC, read as this host's
  /// CLOCK_MONOTONIC minus `clock_offset_ns` (the launcher's measurement, known to
  /// +-`clock_uncertainty_ns`; both 0 on the clock's host). False: a clock of a test.
  bool on_reference_clock = false;
  std::int64_t clock_offset_ns = 0, clock_uncertainty_ns = 0;
};

/// With `link`, the metrics also hold the agent's link counters under "link"; with
/// `realtime`, the loop figures under "realtime".
void write_robot_metrics(const std::string& dir, const method::RobotSetup& robot,
                         const method::AgentMetrics& metrics, std::int64_t steps_done,
                         const std::string& failure, const LinkReport* link = nullptr,
                         const RealtimeReport* realtime = nullptr);

/// Where a distributed run met: recorded in run.json as "dds": {"tag", "domain"}.
struct TransportInfo {
  std::string tag;           ///< Cyclone discovery tag
  std::uint32_t domain = 0;  ///< DDS domain id
};

/// scenario.yaml (the text as run) and run.json (name, hash, version, command line, and the
/// DDS tag and domain of a distributed run).
void write_run_metadata(const std::string& dir, const scenario::Scenario& scenario,
                        const std::string& command_line,
                        const std::optional<TransportInfo>& transport = std::nullopt);

struct RunSummary {
  std::string status;  ///< "completed" or "failed"
  std::string failure;
  double final_time = 0.0;
  double final_spread = 0.0;
  std::vector<std::pair<double, double>> checkpoint_spread;  ///< (t, spread)
  std::optional<double> convergence_time;  ///< first t after which spread <= tolerance
  std::vector<double> consensus_point;     ///< mean final position of all robots
  double peak_torque = 0.0;
  double peak_torque_after_settle = 0.0;
  double patch_ratio = 0.0;
  bool patch_held = false;
  std::int64_t retractions = 0;
  bool finite = true;
  /// One line for a terminal.
  std::string one_line(const scenario::Scenario& scenario) const;
};

/// Reads every robot CSV and metrics file in `dir`, computes the network figures (spread,
/// convergence, consensus point) and writes summary.json. `failure` is "" for a full run.
RunSummary summarize_run(const std::string& dir, const scenario::Scenario& scenario,
                         const std::string& failure);

/// summary.json of a run that did not finish: status "failed", the reason, and per robot what
/// its own files say (steps done, status), also when some robot left nothing readable.
void write_failed_run_summary(const std::string& dir, const scenario::Scenario& scenario,
                              const std::string& failure);

/// An upper bound of what a run writes into its folder [bytes]: every robot's CSV rows with
/// every number at the longest text a double takes (24 characters and its separator), and a
/// few kB per robot and per run for the metrics, the summary and the run's own files.
std::uintmax_t run_size_bound(const scenario::Scenario& scenario);
/// Refuses, before anything is written, a run that may not fit: throws std::runtime_error
/// naming `target`'s file system, the bound and the free space when less is available.
void require_room_for_run(const scenario::Scenario& scenario, const std::string& target);

/// A run folder that appears complete or not at all: files go into a staging folder next to
/// the target, which is renamed into place by commit(). The staging folder is made by mkdtemp
/// (an unpredictable name, 0700, made by this process or not at all) and checked; in place it
/// gets the mode the user's umask gives a new folder.
class RunFolder {
 public:
  /// Throws RunTargetRefused for a target check_run_target refuses (an existing target without
  /// `overwrite`, or one --overwrite may not replace). Finds the staging folders that dead
  /// processes of this user (a launcher killed with SIGKILL) left in `target`'s parent folder:
  /// they are kept, for inspection, and listed by stale_partials() for the caller to report.
  RunFolder(std::string target, bool overwrite);
  ~RunFolder();  ///< removes the staging folder if commit() was not reached
  RunFolder(const RunFolder&) = delete;
  RunFolder& operator=(const RunFolder&) = delete;
  const std::string& staging() const { return staging_; }
  const std::string& target() const { return target_; }
  /// Moves the run into place (atomically replacing a previous run folder with --overwrite).
  /// If the target changed during the run so that it may no longer be replaced, throws and
  /// keeps the staging folder, saying where.
  void commit();
  /// "PATH: the partial folder of a run whose process (pid N) is gone", one per folder found.
  const std::vector<std::string>& stale_partials() const { return stale_; }

 private:
  void find_stale_staging();
  std::string target_, staging_;
  std::vector<std::string> stale_;
  bool overwrite_;
  bool committed_ = false;
  bool kept_ = false;  ///< commit() failed: the staging folder holds the only copy of the run
};

}  // namespace consensus::run
