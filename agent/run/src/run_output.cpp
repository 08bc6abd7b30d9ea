#include "consensus/run/run_output.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "consensus/plant/planar_arm.hpp"
#include "consensus/run/network_output.hpp"
#include "consensus/run/run_target.hpp"
#include "network_summary.hpp"

using consensus::method::AgentMetrics;
using consensus::method::AgentRecord;
using consensus::method::RobotSetup;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;
using consensus::scenario::scenario_hash;

#ifndef CONSENSUS_VERSION
#define CONSENSUS_VERSION "unknown"
#endif

namespace fs = std::filesystem;

namespace consensus::run {

std::string join_command_line(int argc, const char* const* argv) {
  std::string line;
  for (int i = 0; i < argc; ++i) line += (i ? " " : "") + std::string(argv[i]);
  return line;
}

std::string strip_trailing_slashes(std::string path) {
  while (path.size() > 1 && path.back() == '/') path.pop_back();
  return path;
}

std::string robot_csv_name(int robot_id) { return "robot_" + std::to_string(robot_id) + ".csv"; }
std::string robot_link_name(int robot_id) {
  return "robot_" + std::to_string(robot_id) + "_link.json";
}

std::string robot_metrics_name(int robot_id) {
  return "robot_" + std::to_string(robot_id) + ".json";
}

std::string robot_csv_header(int dof, int num_parameters) {
  std::string header = "t";
  for (const char* prefix : {"q", "qdot", "vhat", "tau"})
    for (int k = 1; k <= dof; ++k) header += "," + std::string(prefix) + std::to_string(k);
  for (int k = 1; k <= num_parameters; ++k) header += ",ahat" + std::to_string(k);
  return header;
}

std::string format_double(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

namespace {
/// "cannot write PATH: No space left on device": what failed, where, and errno's text. A
/// std::system_error, so that callers tell a failed write (the machine's fault) from a run's
/// own failure by its type, not by its words.
[[noreturn]] void throw_write_error(const std::string& what, const std::string& path, int error) {
  throw std::system_error(error, std::generic_category(), what + " " + path);
}

}  // namespace

void write_all(int fd, const char* data, std::size_t size, const std::string& path) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw_write_error("cannot write", path, n < 0 ? errno : ENOSPC);
    data += n;
    size -= std::size_t(n);
  }
}

namespace {

int create_file(const std::string& path) {
  // 0666: the user's umask decides (077 keeps a run to its owner, 002 shares it with a group).
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) throw_write_error("cannot create", path, errno);
  return fd;
}

void close_file(int fd, const std::string& path) {
  if (::close(fd) != 0 && errno != EINTR) throw_write_error("cannot write", path, errno);
}

void append_number(std::string& line, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  line.push_back(',');
  line.append(buffer, result.ptr);
}

void write_json(const fs::path& path, const nlohmann::json& value) {
  write_text_file(path.string(), value.dump(2) + '\n');
}

/// The JSON in `path`; a missing, cut or malformed file is named in the error.
nlohmann::json read_json(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("missing " + path.string());
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::runtime_error(path.string() + " is incomplete or not JSON (byte " +
                             std::to_string(e.byte) + ")");
  }
}

nlohmann::json to_json(const Eigen::VectorXd& v) {
  return nlohmann::json(std::vector<double>(v.data(), v.data() + v.size()));
}
}  // namespace

void write_text_file(const std::string& path, const std::string& text) {
  const int fd = create_file(path);
  try {
    write_all(fd, text.data(), text.size(), path);
  } catch (...) {
    ::close(fd);
    throw;
  }
  close_file(fd, path);
}

RobotCsvWriter::RobotCsvWriter(const std::string& path, const RobotSetup& robot)
    : path_(path), fd_(create_file(path)) {
  buffer_ = robot_csv_header(robot.dof(), robot.num_parameters()) + '\n';
  flush();
}

RobotCsvWriter::~RobotCsvWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void RobotCsvWriter::flush() {
  if (fd_ < 0) throw std::runtime_error("cannot write " + path_ + ": already closed");
  try {
    write_all(fd_, buffer_.data(), buffer_.size(), path_);
  } catch (...) {
    buffer_.clear();  // written in part: the file is broken, and a retry would say so again
    throw;
  }
  buffer_.clear();
}

void RobotCsvWriter::write(const AgentRecord& r) {
  line_.clear();
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, r.t);
  line_.append(buffer, result.ptr);
  for (const Eigen::VectorXd* v : {&r.q, &r.qdot, &r.vhat, &r.tau, &r.ahat})
    for (Eigen::Index i = 0; i < v->size(); ++i) append_number(line_, (*v)[i]);
  line_.push_back('\n');
  buffer_ += line_;
  ++rows_;
  if ((rows_ & 63) == 0) flush();  // a killed process keeps all but the last few rows
}

void RobotCsvWriter::close() {
  flush();
  const int fd = fd_;
  fd_ = -1;
  close_file(fd, path_);
}

bool is_output_step(const Scenario& scenario, std::int64_t k) {
  return k % scenario.output.every == 0 || k == scenario.steps;
}

namespace {
nlohmann::json timing_json(const TimingFigures& f) {
  return {{"p50_s", f.p50}, {"p99_s", f.p99}, {"max_s", f.max}, {"count", f.count}};
}
}  // namespace

void write_robot_metrics(const std::string& dir, const RobotSetup& robot, const AgentMetrics& m,
                         std::int64_t steps_done, const std::string& failure,
                         const LinkReport* link, const RealtimeReport* realtime) {
  nlohmann::json j;
  j["id"] = robot.id;
  j["dof"] = robot.dof();
  j["steps_done"] = steps_done;
  j["status"] = failure.empty() ? "completed" : "failed";
  if (!failure.empty()) j["failure"] = failure;
  j["lambda1"] = robot.gains.lambda1;
  j["true_parameters"] = to_json(robot.true_parameters);
  j["peak_torque"] = m.peak_torque;
  j["peak_torque_after_0_5s"] = m.peak_torque_after_settle;
  j["patch_ratio"] = m.patch_ratio;
  j["max_velocity_error_after_1s"] = m.max_velocity_error_after_1s;
  j["retractions"] = m.retractions;
  j["floor_activations"] = m.floor_activations;
  j["final_velocity"] = m.final_velocity;
  j["final_velocity_error"] = m.final_velocity_error;
  if (link) {
    nlohmann::json l;
    l["address"] = link->address;
    for (const auto& [name, value] : plant::counter_fields(link->counters)) l[name] = value;
    l["success_rate_last_100"] = link->counters.success_rate;
    l["commands_sent"] = link->commands_sent;
    l["retransmissions"] = link->retransmissions;
    l["warnings"] = link->warnings;
    j["link"] = l;
  }
  if (realtime) {
    nlohmann::json r;
    r["pacing"] = realtime->pacing;
    r["host"] = realtime->host;
    r["cycles"] = realtime->cycles;
    r["deadline_misses"] = realtime->deadline_misses;
    r["period_jitter"] = timing_json(realtime->jitter);
    r["wake_latency"] = timing_json(realtime->wake_latency);
    nlohmann::json edges = nlohmann::json::array();
    std::int64_t late = 0;
    for (const RealtimeReport::Edge& e : realtime->edges) {
      edges.push_back({{"from", e.from},
                       {"delay_steps", e.delay_steps},
                       {"late_samples", e.late_samples},
                       {"latency", timing_json(e.latency)}});
      late += e.late_samples;
    }
    r["late_samples"] = late;
    r["edges"] = edges;
    // The offset measured for this host, so that a robot's figures are read on the clock they
    // were taken on (docs/hardware.md, "The figures").
    r["time_base"] = {
        {"clock",
         realtime->on_reference_clock ? "CLOCK_MONOTONIC of the clock's host" : "a test's clock"},
        {"measured_offset", realtime->clock_offset_ns != 0 || realtime->clock_uncertainty_ns != 0},
        {"offset_s", double(realtime->clock_offset_ns) * 1e-9},
        {"uncertainty_s", double(realtime->clock_uncertainty_ns) * 1e-9}};
    j["realtime"] = r;
  }
  write_json(fs::path(dir) / robot_metrics_name(robot.id), j);
}

void write_run_metadata(const std::string& dir, const Scenario& scenario,
                        const std::string& command_line,
                        const std::optional<TransportInfo>& transport) {
  write_text_file((fs::path(dir) / "scenario.yaml").string(), scenario.source_text);
  nlohmann::json j;
  j["scenario"] = scenario.name;
  j["scenario_file"] = scenario.source_file;
  j["scenario_hash"] = scenario_hash(scenario);
  j["version"] = CONSENSUS_VERSION;
  j["command_line"] = command_line;
  j["robots"] = int(scenario.robots.size());
  j["step"] = scenario.step;
  j["steps"] = scenario.steps;
  if (transport) j["dds"] = {{"tag", transport->tag}, {"domain", transport->domain}};
  write_json(fs::path(dir) / "run.json", j);
}

namespace {
struct RobotTrace {
  std::vector<double> t;
  std::vector<std::vector<double>> q;  // per row
};

RobotTrace read_positions(const fs::path& path, int dof) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  std::string line;
  std::getline(in, line);  // header
  RobotTrace trace;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const char* p = line.data();
    const char* end = p + line.size();
    std::vector<double> values;
    values.reserve(std::size_t(dof) + 1);
    for (int c = 0; c <= dof && p < end; ++c) {
      double v = 0.0;
      const auto result = std::from_chars(p, end, v);
      if (result.ec != std::errc()) throw std::runtime_error("malformed row in " + path.string());
      values.push_back(v);
      p = result.ptr;
      if (p < end && *p == ',') ++p;
    }
    if (int(values.size()) != dof + 1) throw std::runtime_error("short row in " + path.string());
    trace.t.push_back(values[0]);
    trace.q.emplace_back(values.begin() + 1, values.end());
  }
  return trace;
}
}  // namespace

std::int64_t expected_csv_rows(const Scenario& scenario) {
  // Step k's row is written when step k is done, for k % every == 0, and the row of the last
  // step K: ceil(K / every) rows before K, plus K's.
  const std::int64_t every = scenario.output.every, K = scenario.steps;
  return (K + every - 1) / every + 1;
}

std::string check_robot_files(const std::string& dir, const Scenario& scenario, int robot_id) {
  const fs::path metrics_path = fs::path(dir) / robot_metrics_name(robot_id);
  const fs::path csv_path = fs::path(dir) / robot_csv_name(robot_id);
  try {
    const nlohmann::json m = read_json(metrics_path);
    const std::string status = m.value("status", "");
    if (status != "completed")
      return metrics_path.string() + " says status '" + status + "'" +
             (m.contains("failure") ? ": " + m["failure"].dump() : "");
    const std::int64_t done = m.value("steps_done", std::int64_t(-1));
    if (done != scenario.steps)
      return metrics_path.string() + " says steps_done " + std::to_string(done) + ", the run has " +
             std::to_string(scenario.steps);
  } catch (const std::exception& e) {
    return e.what();
  }
  std::ifstream in(csv_path, std::ios::binary);
  if (!in) return "missing " + csv_path.string();
  std::string line;
  if (!std::getline(in, line) || line.empty() || line[0] != 't')
    return csv_path.string() + " has no header";
  const auto columns = std::count(line.begin(), line.end(), ',');
  std::int64_t rows = 0;
  bool cut = false;
  while (std::getline(in, line)) {
    cut = in.eof();  // the last line lacks its newline
    if (std::count(line.begin(), line.end(), ',') != columns || cut)
      return csv_path.string() + " is cut at row " + std::to_string(rows + 1);
    ++rows;
  }
  const std::int64_t expected = expected_csv_rows(scenario);
  if (rows != expected)
    return csv_path.string() + " has " + std::to_string(rows) + " rows, the run " +
           std::to_string(expected) + " (steps " + std::to_string(scenario.steps) +
           ", one row every " + std::to_string(scenario.output.every) + ")";
  return "";
}

namespace {
/// The run's real-time figures over all robots: sums, and the worst of each robot's figures.
nlohmann::json realtime_totals(const nlohmann::json& robots) {
  std::int64_t cycles = 0, misses = 0, late = 0, late_commands = 0, watchdog_trips = 0;
  double jitter_p99 = 0, jitter_max = 0, latency_p99 = 0, latency_max = 0;
  for (const nlohmann::json& robot : robots) {
    if (robot.contains("robot_side")) {  // also of a robot whose agent left no metrics
      late_commands += robot["robot_side"].value("late_commands", std::int64_t(0));
      watchdog_trips += robot["robot_side"].value("watchdog_trips", std::int64_t(0));
    }
    if (!robot.contains("realtime")) continue;
    const nlohmann::json& r = robot["realtime"];
    cycles += r.value("cycles", std::int64_t(0));
    misses += r.value("deadline_misses", std::int64_t(0));
    late += r.value("late_samples", std::int64_t(0));
    jitter_p99 = std::max(jitter_p99, r["period_jitter"].value("p99_s", 0.0));
    jitter_max = std::max(jitter_max, r["period_jitter"].value("max_s", 0.0));
    for (const nlohmann::json& e : r["edges"]) {
      latency_p99 = std::max(latency_p99, e["latency"].value("p99_s", 0.0));
      latency_max = std::max(latency_max, e["latency"].value("max_s", 0.0));
    }
  }
  return {{"cycles", cycles},
          {"deadline_misses", misses},
          {"deadline_miss_fraction", cycles ? double(misses) / double(cycles) : 0.0},
          {"late_samples", late},
          {"worst_period_jitter_p99_s", jitter_p99},
          {"worst_period_jitter_max_s", jitter_max},
          {"worst_latency_p99_s", latency_p99},
          {"worst_latency_max_s", latency_max},
          {"robot_late_commands", late_commands},
          {"robot_watchdog_trips", watchdog_trips}};
}
}  // namespace

namespace {
/// Every refused link datagram of the run, in words, from both sides of every link (the
/// agents' robot_<id>.json and the consensus-robots' robot_<id>_link.json, as in `robots`):
/// a healthy link refuses nothing (docs/hardware.md, "Threat model and keys").
nlohmann::json link_warnings(const nlohmann::json& robots) {
  nlohmann::json all = nlohmann::json::array();
  for (const nlohmann::json& r : robots) {
    for (const char* side : {"robot_side", "link"})
      if (r.contains(side) && r[side].is_object() && r[side].contains("warnings") &&
          r[side]["warnings"].is_array())
        for (const nlohmann::json& w : r[side]["warnings"]) all.push_back(w);
  }
  return all;
}
}  // namespace

RunSummary summarize_run(const std::string& dir, const Scenario& scenario,
                         const std::string& failure) {
  RunSummary s;
  s.failure = failure;
  s.status = failure.empty() ? "completed" : "failed";
  std::vector<RobotTrace> traces;
  nlohmann::json robots = nlohmann::json::array();
  for (const RobotSpec& robot : scenario.robots) {
    traces.push_back(read_positions(fs::path(dir) / robot_csv_name(robot.id), robot.dof()));
    const nlohmann::json m = read_json(fs::path(dir) / robot_metrics_name(robot.id));
    s.peak_torque = std::max(s.peak_torque, m.at("peak_torque").get<double>());
    s.peak_torque_after_settle =
        std::max(s.peak_torque_after_settle, m.at("peak_torque_after_0_5s").get<double>());
    s.patch_ratio = std::max(s.patch_ratio, m.at("patch_ratio").get<double>());
    s.retractions += m.at("retractions").get<std::int64_t>();
    nlohmann::json entry = m;
    // A consensus-robot's own figures (late commands, watchdog trips), if it ran one.
    const fs::path robot_side = fs::path(dir) / robot_link_name(robot.id);
    if (fs::exists(robot_side)) entry["robot_side"] = read_json(robot_side);
    robots.push_back(entry);
  }
  // Rows common to every robot (a failed run may have stopped robots at different steps).
  std::size_t rows = std::numeric_limits<std::size_t>::max();
  for (const auto& trace : traces) rows = std::min(rows, trace.t.size());
  if (traces.empty() || rows == 0) throw std::runtime_error("no rows written in " + dir);

  const int dof = scenario.robots[0].dof();
  std::vector<double> spread(rows, 0.0);
  for (std::size_t r = 0; r < rows; ++r) {
    spread[r] = run::spread(traces.size(), std::size_t(dof),
                            [&](std::size_t i, std::size_t k) { return traces[i].q[r][k]; });
    for (const auto& trace : traces)
      for (int k = 0; k < dof; ++k)
        if (!std::isfinite(trace.q[r][std::size_t(k)])) s.finite = false;
  }
  const std::vector<double>& times = traces[0].t;
  s.final_time = times[rows - 1];
  s.final_spread = spread[rows - 1];
  for (double tc : scenario.output.checkpoints) {
    const std::int64_t k = std::llround(tc / scenario.step);
    for (std::size_t r = 0; r < rows; ++r)
      if (std::llround(times[r] / scenario.step) == k)
        s.checkpoint_spread.push_back({tc, spread[r]});
  }
  const double tol = scenario.output.convergence_tolerance;
  if (s.final_spread <= tol) {
    std::size_t first = rows - 1;
    while (first > 0 && spread[first - 1] <= tol) --first;
    s.convergence_time = times[first];
  }
  s.consensus_point.assign(std::size_t(dof), 0.0);
  for (const auto& trace : traces)
    for (int k = 0; k < dof; ++k)
      s.consensus_point[std::size_t(k)] +=
          trace.q[rows - 1][std::size_t(k)] / double(traces.size());
  s.patch_held = s.patch_ratio < 1.0;

  nlohmann::json j;
  j["scenario"] = scenario.name;
  j["scenario_hash"] = scenario_hash(scenario);
  j["status"] = s.status;
  if (!failure.empty()) j["failure"] = failure;
  j["step"] = scenario.step;
  j["horizon"] = scenario.horizon();
  j["final_time"] = s.final_time;
  j["final_spread"] = s.final_spread;
  nlohmann::json checkpoints = nlohmann::json::array();
  for (const auto& [t, value] : s.checkpoint_spread)
    checkpoints.push_back({{"t", t}, {"spread", value}});
  j["spread"] = checkpoints;
  j["convergence_tolerance"] = tol;
  j["convergence_time"] =
      s.convergence_time ? nlohmann::json(*s.convergence_time) : nlohmann::json();
  j["consensus_point"] = s.consensus_point;
  j["peak_torque"] = s.peak_torque;
  j["peak_torque_after_0_5s"] = s.peak_torque_after_settle;
  j["patch_ratio"] = s.patch_ratio;
  j["patch_held"] = s.patch_held;
  j["retractions"] = s.retractions;
  j["finite"] = s.finite;
  j["robots"] = robots;
  j["link_warnings"] = link_warnings(robots);
  if (robots.size() && robots[0].contains("realtime")) j["realtime"] = realtime_totals(robots);
  j["edges"] = edge_summary(dir, scenario);  // docs/networks.md
  if (scenario.output.network_trace) merge_network_trace(dir, scenario);
  remove_edge_rows(dir, scenario);  // run.mcap has them
  write_json(fs::path(dir) / "summary.json", j);
  return s;
}

void write_failed_run_summary(const std::string& dir, const Scenario& scenario,
                              const std::string& failure) {
  nlohmann::json j;
  j["scenario"] = scenario.name;
  j["scenario_hash"] = scenario_hash(scenario);
  j["status"] = "failed";
  j["failure"] = failure;
  nlohmann::json robots = nlohmann::json::array();
  for (const RobotSpec& robot : scenario.robots) {
    nlohmann::json r;
    r["id"] = robot.id;
    const fs::path path = fs::path(dir) / robot_metrics_name(robot.id);
    std::ifstream in(path);
    const bool written = bool(in);
    const nlohmann::json m = written ? nlohmann::json::parse(in, nullptr, false) : nlohmann::json();
    if (m.is_object()) {
      r["status"] = m.value("status", "unknown");
      r["steps_done"] = m.value("steps_done", std::int64_t(0));
      if (m.contains("failure")) r["failure"] = m["failure"];
      if (m.contains("realtime")) r["realtime"] = m["realtime"];  // the figures up to the end
      if (m.contains("link")) r["link"] = m["link"];
    } else if (written) {
      r["status"] =
          robot_metrics_name(robot.id) + " is incomplete or not JSON (cut while written?)";
    } else {
      r["status"] = "no metrics written (the process did not finish)";
    }
    const fs::path robot_side = fs::path(dir) / robot_link_name(robot.id);
    if (fs::exists(robot_side)) {  // a consensus-robot's figures: who stopped its arm, and why
      std::ifstream side(robot_side);
      const nlohmann::json c = nlohmann::json::parse(side, nullptr, false);
      if (c.is_object()) r["robot_side"] = c;
    }
    robots.push_back(r);
  }
  j["robots"] = robots;
  j["link_warnings"] = link_warnings(robots);
  if (std::any_of(robots.begin(), robots.end(),
                  [](const nlohmann::json& r) { return r.contains("realtime"); }))
    j["realtime"] = realtime_totals(robots);
  write_json(fs::path(dir) / "summary.json", j);
}

std::string RunSummary::one_line(const Scenario& scenario) const {
  std::ostringstream line;
  line << scenario.name << ": " << status << " at t = " << final_time << " s, spread "
       << final_spread;
  if (convergence_time)
    line << ", converged (< " << scenario.output.convergence_tolerance
         << ") at t = " << *convergence_time << " s";
  line << ", consensus [";
  for (std::size_t k = 0; k < consensus_point.size(); ++k)
    line << (k ? ", " : "") << consensus_point[k];
  line << "], peak |tau| " << peak_torque << " Nm (" << peak_torque_after_settle
       << " after 0.5 s), patch " << patch_ratio << (patch_held ? " held" : " LEFT")
       << ", retractions " << retractions;
  if (!failure.empty()) line << " - " << failure;
  return line.str();
}

std::uintmax_t run_size_bound(const Scenario& scenario) {
  constexpr std::uintmax_t kNumberBytes = 25;      // "-2.2250738585072014e-308" and a comma
  constexpr std::uintmax_t kPerRobotFiles = 8192;  // robot_<id>.json, the CSV header, link files
  constexpr std::uintmax_t kPerRunFiles = 65536;   // summary.json, run.json, dds.xml, the scenario
  const std::int64_t every = scenario.output.every;
  const std::uintmax_t rows = std::uintmax_t((scenario.steps + every - 1) / every + 1);
  std::uintmax_t bytes = kPerRunFiles + scenario.source_text.size();
  for (const RobotSpec& robot : scenario.robots) {
    const std::uintmax_t n = std::uintmax_t(robot.dof());
    const std::uintmax_t columns =
        1 + 4 * n +
        std::uintmax_t(plant::PlanarArmModel(robot.dof(), scenario.gravity).num_parameters());
    bytes += kPerRobotFiles + rows * columns * kNumberBytes;
  }
  return bytes + network_output_bound(scenario);
}

void require_room_for_run(const Scenario& scenario, const std::string& target) {
  // The nearest folder that exists already: the run folder and its parents are made later.
  fs::path where = fs::absolute(target);
  while (!where.empty() && !fs::exists(where) && where != where.parent_path())
    where = where.parent_path();
  std::error_code error;
  const fs::space_info space = fs::space(where, error);
  if (error) return;  // no figure to compare with: the checked writes still catch a full disk
  const std::uintmax_t needed = run_size_bound(scenario);
  auto megabytes = [](std::uintmax_t bytes) {
    char text[32];
    std::snprintf(text, sizeof text, "%.1f MB", double(bytes) / 1e6);
    return std::string(text);
  };
  if (space.available < needed)
    throw std::runtime_error(
        "not enough room for the run in " + where.string() + ": it writes up to " +
        megabytes(needed) + " (" + std::to_string(scenario.robots.size()) + " robot CSVs of " +
        std::to_string((scenario.steps + scenario.output.every - 1) / scenario.output.every + 1) +
        " rows), " + megabytes(space.available) + " are free");
}

RunFolder::RunFolder(std::string target, bool overwrite)
    : target_(std::move(target)), overwrite_(overwrite) {
  target_ = strip_trailing_slashes(std::move(target_));
  check_run_target(target_, overwrite_);
  find_stale_staging();
  // mkdtemp: a name no one can guess and take first, made by this call (0700) or not at all;
  // the pid in it lets a later run tell a killed launch's folder (find_stale_staging).
  std::string pattern = target_ + ".partial-" + std::to_string(::getpid()) + "-XXXXXX";
  if (!::mkdtemp(pattern.data()))
    throw std::runtime_error("cannot make the staging folder " + pattern + " next to " + target_ +
                             ": " + std::strerror(errno));
  staging_ = pattern;
  // Checked on the folder itself (opened without following a link): a folder, this user's,
  // 0700 (an umask that took the owner's bits too is undone here, the final mode is its own).
  const int fd = ::open(staging_.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  struct stat info {};
  bool private_folder =
      fd >= 0 && ::fstat(fd, &info) == 0 && S_ISDIR(info.st_mode) && info.st_uid == ::geteuid();
  if (private_folder && (info.st_mode & 07777) != 0700) private_folder = ::fchmod(fd, 0700) == 0;
  if (fd >= 0) ::close(fd);
  if (!private_folder) {
    // Not what mkdtemp makes: leave it alone (it may be someone else's) and stop.
    const std::string what = staging_;
    staging_.clear();
    throw std::runtime_error("the staging folder " + what +
                             " is not a private folder of this user after it was made "
                             "(owner or mode changed): refusing to write the run into it");
  }
}

// A launcher killed with SIGKILL cannot remove its staging folder. The next run into the same
// parent folder recognises it by its name (<target>.partial-<pid>[-XXXXXX]), its owner (this
// user: another user's folder is none of ours) and a pid no process has any more, and reports
// it; what it holds (the CSVs up to the kill) is not thrown away.
void RunFolder::find_stale_staging() {
  const fs::path target(target_);
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string marker = ".partial-";
  std::error_code error;
  for (const auto& entry : fs::directory_iterator(parent, error)) {
    const std::string name = entry.path().filename().string();
    const auto at = name.rfind(marker);
    if (at == std::string::npos || at == 0) continue;
    struct stat info {};
    if (::lstat(entry.path().c_str(), &info) != 0 || !S_ISDIR(info.st_mode) ||
        info.st_uid != ::geteuid())
      continue;
    std::string digits = name.substr(at + marker.size());
    digits = digits.substr(0, digits.find('-'));
    if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    const long pid = std::strtol(digits.c_str(), nullptr, 10);
    if (pid > 0 && ::kill(pid_t(pid), 0) != 0 && errno == ESRCH)
      stale_.push_back(entry.path().string() + ": the partial folder of a run whose process (pid " +
                       digits + ") is gone; kept for inspection, remove it when done");
  }
  std::sort(stale_.begin(), stale_.end());
}

RunFolder::~RunFolder() {
  if (!committed_ && !kept_ && !staging_.empty()) {
    std::error_code ignored;
    fs::remove_all(staging_, ignored);
  }
}

void RunFolder::commit() {
  // Private while the run wrote it; in place, the mode of any folder the user makes.
  if (::chmod(staging_.c_str(), 0777 & ~current_umask()) != 0)
    throw std::runtime_error("cannot set the mode of " + staging_ + ": " + std::strerror(errno));
  auto keep = [&](const std::string& why) {
    kept_ = true;
    throw std::runtime_error(why + "; the run is kept in " + staging_);
  };
  struct stat info {};
  if (::lstat(target_.c_str(), &info) == 0) {
    // Checked before the run; checked again, as the target may have changed since.
    const std::string refusal = run_target_refusal(target_, target_facts(target_), overwrite_);
    if (!refusal.empty()) keep(refusal);
    // One atomic step: the new run in place, the previous one where the staging folder was.
    if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_EXCHANGE) == 0) {
      committed_ = true;
      std::error_code ignored;
      fs::remove_all(staging_, ignored);
      return;
    }
    if (errno != EINVAL && errno != ENOSYS)
      keep("cannot move the run into place at " + target_ + ": " + std::strerror(errno));
    // A file system without the exchange: the previous run aside first, under a name of ours.
    std::string old = target_ + ".old-XXXXXX";
    if (!::mkdtemp(old.data()))
      keep("cannot make a folder next to " + target_ + ": " + std::strerror(errno));
    if (::rename(target_.c_str(), old.c_str()) != 0) {
      const int error = errno;
      ::rmdir(old.c_str());
      keep("cannot move the previous run " + target_ + " aside: " + std::strerror(error));
    }
    if (::rename(staging_.c_str(), target_.c_str()) != 0) {
      const int error = errno;
      ::rename(old.c_str(), target_.c_str());
      keep("cannot move the run into place at " + target_ + ": " + std::strerror(error));
    }
    committed_ = true;
    std::error_code ignored;
    fs::remove_all(old, ignored);
    return;
  }
  // No target: the name must still be free when the run lands (someone may have taken it).
  if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_NOREPLACE) != 0) {
    if (errno == EEXIST) keep(target_ + " was made by someone else while the run ran");
    if ((errno != EINVAL && errno != ENOSYS) || ::rename(staging_.c_str(), target_.c_str()) != 0)
      keep("cannot move the run into place at " + target_ + ": " + std::strerror(errno));
  }
  committed_ = true;
}

}  // namespace consensus::run
