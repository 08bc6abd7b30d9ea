#include "consensus/run_output.hpp"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "consensus/plant/planar_arm.hpp"

#ifndef CONSENSUS_VERSION
#define CONSENSUS_VERSION "unknown"
#endif

namespace fs = std::filesystem;

namespace consensus {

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
void append_number(std::string& line, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  line.push_back(',');
  line.append(buffer, result.ptr);
}

void write_json(const fs::path& path, const nlohmann::json& value) {
  std::ofstream out(path);
  out << value.dump(2) << '\n';
  out.close();
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

nlohmann::json to_json(const Eigen::VectorXd& v) {
  return nlohmann::json(std::vector<double>(v.data(), v.data() + v.size()));
}
}  // namespace

RobotCsvWriter::RobotCsvWriter(const std::string& path, const RobotSetup& robot)
    : path_(path), out_(path, std::ios::binary | std::ios::trunc) {
  if (!out_) throw std::runtime_error("cannot create " + path);
  out_ << robot_csv_header(robot.dof(), robot.num_parameters()) << '\n';
  out_.flush();
}

void RobotCsvWriter::write(const AgentRecord& r) {
  line_.clear();
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, r.t);
  line_.append(buffer, result.ptr);
  for (const Eigen::VectorXd* v : {&r.q, &r.qdot, &r.vhat, &r.tau, &r.ahat})
    for (Eigen::Index i = 0; i < v->size(); ++i) append_number(line_, (*v)[i]);
  line_.push_back('\n');
  out_.write(line_.data(), std::streamsize(line_.size()));
  ++rows_;
  if ((rows_ & 63) == 0) out_.flush();  // a killed process keeps all but the last few rows
}

void RobotCsvWriter::close() {
  out_.flush();
  out_.close();
  if (!out_) throw std::runtime_error("error while writing " + path_);
}

bool is_output_step(const Scenario& scenario, std::int64_t k) {
  return k % scenario.output.every == 0 || k == scenario.steps;
}

void write_robot_metrics(const std::string& dir, const RobotSetup& robot, const AgentMetrics& m,
                         std::int64_t steps_done, const std::string& failure,
                         const LinkReport* link) {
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
    j["link"] = l;
  }
  write_json(fs::path(dir) / robot_metrics_name(robot.id), j);
}

void write_run_metadata(const std::string& dir, const Scenario& scenario,
                        const std::string& command_line,
                        const std::optional<TransportInfo>& transport) {
  {
    std::ofstream out(fs::path(dir) / "scenario.yaml", std::ios::binary);
    out << scenario.source_text;
    out.close();
    if (!out) throw std::runtime_error("cannot write scenario.yaml in " + dir);
  }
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

RunSummary summarize_run(const std::string& dir, const Scenario& scenario,
                         const std::string& failure) {
  RunSummary s;
  s.failure = failure;
  s.status = failure.empty() ? "completed" : "failed";
  std::vector<RobotTrace> traces;
  nlohmann::json robots = nlohmann::json::array();
  for (const RobotSpec& robot : scenario.robots) {
    traces.push_back(read_positions(fs::path(dir) / robot_csv_name(robot.id), robot.dof()));
    std::ifstream in(fs::path(dir) / robot_metrics_name(robot.id));
    if (!in) throw std::runtime_error("missing " + robot_metrics_name(robot.id) + " in " + dir);
    const nlohmann::json m = nlohmann::json::parse(in);
    s.peak_torque = std::max(s.peak_torque, m.at("peak_torque").get<double>());
    s.peak_torque_after_settle =
        std::max(s.peak_torque_after_settle, m.at("peak_torque_after_0_5s").get<double>());
    s.patch_ratio = std::max(s.patch_ratio, m.at("patch_ratio").get<double>());
    s.retractions += m.at("retractions").get<std::int64_t>();
    robots.push_back(m);
  }
  // Rows common to every robot (a failed run may have stopped robots at different steps).
  std::size_t rows = std::numeric_limits<std::size_t>::max();
  for (const auto& trace : traces) rows = std::min(rows, trace.t.size());
  if (traces.empty() || rows == 0) throw std::runtime_error("no rows written in " + dir);

  const int dof = scenario.robots[0].dof();
  std::vector<double> spread(rows, 0.0);
  for (std::size_t r = 0; r < rows; ++r) {
    spread[r] = consensus::spread(traces.size(), std::size_t(dof),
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
    std::ifstream in(fs::path(dir) / robot_metrics_name(robot.id));
    const nlohmann::json m = in ? nlohmann::json::parse(in, nullptr, false) : nlohmann::json();
    if (m.is_object()) {
      r["status"] = m.value("status", "unknown");
      r["steps_done"] = m.value("steps_done", std::int64_t(0));
      if (m.contains("failure")) r["failure"] = m["failure"];
    } else {
      r["status"] = "no metrics written (the process did not finish)";
    }
    robots.push_back(r);
  }
  j["robots"] = robots;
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

RunFolder::RunFolder(std::string target, bool overwrite)
    : target_(std::move(target)), overwrite_(overwrite) {
  target_ = strip_trailing_slashes(std::move(target_));
  if (fs::exists(target_) && !overwrite_)
    throw std::runtime_error("run folder " + target_ +
                             " already exists (use --overwrite to replace it)");
  staging_ = target_ + ".partial-" + std::to_string(::getpid());
  fs::remove_all(staging_);
  fs::create_directories(staging_);
}

RunFolder::~RunFolder() {
  if (!committed_) {
    std::error_code ignored;
    fs::remove_all(staging_, ignored);
  }
}

void RunFolder::commit() {
  if (fs::exists(target_)) {
    const std::string old = target_ + ".old-" + std::to_string(::getpid());
    fs::rename(target_, old);
    fs::rename(staging_, target_);
    fs::remove_all(old);
  } else {
    fs::rename(staging_, target_);
  }
  committed_ = true;
}

}  // namespace consensus
