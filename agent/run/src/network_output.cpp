#include "consensus/run/network_output.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <system_error>

#include "consensus/run/run_output.hpp"
#include "network_summary.hpp"

using consensus::method::Agent;
using consensus::method::EdgeUsage;
using consensus::method::InEdge;
using consensus::method::RobotSetup;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;

namespace fs = std::filesystem;

namespace consensus::run {

std::string robot_network_name(int robot_id) {
  return "robot_" + std::to_string(robot_id) + "_network.json";
}
std::string robot_network_trace_name(int robot_id) {
  return "robot_" + std::to_string(robot_id) + "_network.csv";
}
std::string robot_edge_rows_name(int robot_id) {
  return "robot_" + std::to_string(robot_id) + "_edges.csv";
}

std::string robot_edge_rows_file(const Scenario& scenario, int robot_id, bool realtime) {
  if (scenario.in_edges(robot_id).empty()) return "";
  if (scenario.output.network_trace) return robot_network_trace_name(robot_id);
  return scenario.has_network_model() || realtime ? robot_edge_rows_name(robot_id) : "";
}

std::unique_ptr<NetworkTraceWriter> make_edge_rows_writer(const Scenario& scenario,
                                                          const std::string& dir,
                                                          const RobotSetup& robot, bool realtime) {
  const std::string name = robot_edge_rows_file(scenario, robot.id, realtime);
  if (name.empty()) return nullptr;
  return std::make_unique<NetworkTraceWriter>(
      (fs::path(dir) / name).string(), robot,
      scenario.output.network_trace ? nullptr : &scenario,  // the trace has every step
      realtime);
}

void write_edge_usage(const std::string& dir, const RobotSetup& robot,
                      const std::vector<EdgeUsage>& usage) {
  nlohmann::json edges = nlohmann::json::array();
  for (const EdgeUsage& u : usage) {
    const bool counted = u.steps > 0;
    edges.push_back({{"from", u.from},
                     {"to", robot.id},
                     {"samples", u.samples},
                     {"lost", u.lost},
                     {"steps", u.steps},
                     {"delay_min", counted ? double(u.age_min) * robot.step : 0.0},
                     {"delay_mean", counted ? u.age_sum / double(u.steps) * robot.step : 0.0},
                     {"delay_max", counted ? double(u.age_max) * robot.step : 0.0}});
  }
  write_text_file((fs::path(dir) / robot_network_name(robot.id)).string(),
                  nlohmann::json({{"edges", edges}}).dump(2) + '\n');
}

NetworkTraceWriter::NetworkTraceWriter(const std::string& path, const RobotSetup& robot,
                                       const Scenario* rows_of, bool latency)
    : path_(path), to_(robot.id), rows_of_(rows_of), latency_(latency) {
  for (const InEdge& e : robot.in_edges) from_.push_back(e.from);
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "cannot create " + path);
  buffer_ =
      std::string(kNetworkTraceHeader) + (latency ? std::string(",") + kLatencyColumn : "") + '\n';
}

NetworkTraceWriter::~NetworkTraceWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void NetworkTraceWriter::write(std::int64_t step, const Agent& agent,
                               const std::vector<std::int64_t>* latency_ns) {
  if (rows_of_ && !is_output_step(*rows_of_, step)) return;
  const std::vector<std::int64_t>& used = agent.used_samples();
  for (std::size_t j = 0; j < from_.size(); ++j) {
    buffer_ += std::to_string(step);
    buffer_ += ',';
    buffer_ += std::to_string(from_[j]);
    buffer_ += ',';
    buffer_ += std::to_string(to_);
    buffer_ += ',';
    buffer_ += std::to_string(used[j]);
    buffer_ += ',';
    buffer_ += std::to_string(step - used[j]);
    buffer_ += agent.due_lost(j) ? ",1" : ",0";
    if (latency_) {
      buffer_ += ',';
      if (latency_ns && (*latency_ns)[j] != kNoLatency) buffer_ += std::to_string((*latency_ns)[j]);
    }
    buffer_ += '\n';
  }
  if (rows_of_ ? (++rows_ & 63) == 0 : buffer_.size() > (1u << 16)) flush();
}

void NetworkTraceWriter::flush() {
  write_all(fd_, buffer_.data(), buffer_.size(), path_);
  buffer_.clear();
}

void NetworkTraceWriter::close() {
  if (fd_ < 0) return;
  flush();
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0 && errno != EINTR)
    throw std::system_error(errno, std::generic_category(), "cannot write " + path_);
}

void merge_network_trace(const std::string& dir, const Scenario& scenario) {
  // Robots by id: within a step the rows then follow the edges' (to, from) order.
  std::vector<int> ids;
  for (const RobotSpec& r : scenario.robots)
    if (!scenario.in_edges(r.id).empty()) ids.push_back(r.id);
  std::sort(ids.begin(), ids.end());
  std::vector<std::ifstream> parts;
  std::vector<std::size_t> degree;
  // A real-time run's parts carry the measured latency; all parts of a run have one header.
  const std::string with_latency = std::string(kNetworkTraceHeader) + "," + kLatencyColumn;
  std::string run_header;
  for (int id : ids) {
    const fs::path path = fs::path(dir) / robot_network_trace_name(id);
    parts.emplace_back(path);
    std::string header;
    if (!parts.back() || !std::getline(parts.back(), header) ||
        (header != kNetworkTraceHeader && header != with_latency) ||
        (!run_header.empty() && header != run_header))
      throw std::runtime_error("missing or broken " + path.string());
    run_header = header;
    degree.push_back(scenario.in_edges(id).size());
  }
  const std::string out_path = (fs::path(dir) / "network.csv").string();
  std::string text = (run_header.empty() ? std::string(kNetworkTraceHeader) : run_header) + '\n';
  // Step by step, every robot's rows of that step; a failed run ends at the last step every
  // robot reached.
  std::string line, block;
  for (bool complete = !parts.empty(); complete;) {
    block.clear();
    for (std::size_t r = 0; r < parts.size() && complete; ++r)
      for (std::size_t e = 0; e < degree[r] && complete; ++e) {
        complete = bool(std::getline(parts[r], line));
        block += line;
        block += '\n';
      }
    if (complete) text += block;
  }
  write_text_file(out_path, text);
  for (int id : ids) fs::remove(fs::path(dir) / robot_network_trace_name(id));
}

void remove_edge_rows(const std::string& dir, const Scenario& scenario) {
  for (const RobotSpec& r : scenario.robots) fs::remove(fs::path(dir) / robot_edge_rows_name(r.id));
}

std::uintmax_t network_output_bound(const Scenario& scenario) {
  constexpr std::uintmax_t kPerEdgeFigures = 512;  // one edge's entry in robot_<id>_network.json
  // A row: step (13 digits at most), from, to (10 each), used and delay (14 each, signed), the
  // lost flag, a real-time run's latency (20, signed), six commas and the newline.
  constexpr std::uintmax_t kRowBytes = 13 + 10 + 10 + 14 + 14 + 1 + 20 + 7;
  const std::uintmax_t edges = scenario.edges.size();
  std::uintmax_t bytes = edges * kPerEdgeFigures;
  if (scenario.output.network_trace)
    bytes += 2 * edges * std::uintmax_t(scenario.steps + 1) * kRowBytes +
             2 * scenario.robots.size() * 64;
  else  // robot_<id>_edges.csv: with a network model, or in real time
    bytes += edges * std::uintmax_t(expected_csv_rows(scenario)) * kRowBytes +
             scenario.robots.size() * 64;
  return bytes;
}

nlohmann::json edge_summary(const std::string& dir, const Scenario& scenario) {
  nlohmann::json edges = nlohmann::json::array();
  std::vector<int> ids;
  for (const RobotSpec& r : scenario.robots) ids.push_back(r.id);
  std::sort(ids.begin(), ids.end());
  for (int id : ids) {
    std::ifstream in(fs::path(dir) / robot_network_name(id));
    if (!in) continue;  // a robot without in-edges writes none in older runs
    const nlohmann::json part = nlohmann::json::parse(in, nullptr, false);
    if (!part.is_object() || !part.contains("edges")) continue;
    for (const nlohmann::json& e : part["edges"]) edges.push_back(e);
  }
  return edges;
}

}  // namespace consensus::run
