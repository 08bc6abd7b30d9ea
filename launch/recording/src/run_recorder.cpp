#include "consensus/recording/run_recorder.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "consensus/run/run_output.hpp"

using consensus::method::RobotSetup;
using consensus::run::format_double;
using consensus::run::spread;
using consensus::scenario::EdgeSpec;
using consensus::scenario::resolve_robots;
using consensus::scenario::Scenario;
using consensus::scenario::scenario_hash;

#ifndef CONSENSUS_VERSION
#define CONSENSUS_VERSION "unknown"
#endif

namespace consensus::recording {

namespace {

/// JSON Schemas of the channels (docs/recording.md). Both Foxglove and Lichtblick decode
/// "json" messages with a "jsonschema" schema without plugins.
std::string number_list(const char* what) {
  return R"js({"type":"array","items":{"type":["number","null"]},"description":")js" +
         std::string(what) + R"js("})js";
}

std::string robot_state_schema() {
  return R"js({"title":"consensus.RobotState","description":"One row of the robot's CSV (null: not finite)","type":"object","properties":{)js"
         R"js("t":{"type":"number","description":"time [s]"},)js"
         R"js("q":)js" +
         number_list("joint positions [rad]") + "," + R"js("qdot":)js" +
         number_list("joint velocities [rad/s], absent where not known") + "," + R"js("vhat":)js" +
         number_list("observer's velocity estimate [rad/s]") + "," + R"js("tau":)js" +
         number_list("commanded torques [N m]") + "," + R"js("ahat":)js" +
         number_list("parameter estimates") + R"js(},"required":["t","q","vhat","tau","ahat"]})js";
}

// An /edge message means one of two things, by who writes it (RunInfo::constant_edge_delays,
// docs/recording.md "Edges"); each file's schema says which its messages are.
const char* kSenderEdgeSchema =
    R"js({"title":"consensus.EdgeSample","description":"Edge from -> to at each CSV row of its sender (lockstep without a network model): the sample the sender wrote at time t, and the edge's constant delay","type":"object","properties":{)js"
    R"js("t":{"type":"number","description":"time of the sender's row, and of its sample [s]"},)js"
    R"js("applied_delay":{"type":"number","description":"the edge's constant delay, applied to that sample [s]"},)js"
    R"js("lost":{"type":"boolean","description":"always false: without a network model no sample is lost"})js"
    R"js(},"required":["t","applied_delay","lost"]})js";

const char* kReceiverEdgeSchema =
    R"js({"title":"consensus.EdgeSample","description":"Edge from -> to at each CSV row of its receiver (with a network model, and in real time): the age of the sample the receiver's controller used at time t, and whether the sample due then was lost","type":"object","properties":{)js"
    R"js("t":{"type":"number","description":"time of the receiver's row [s]"},)js"
    R"js("applied_delay":{"type":"number","description":"age of the sample used at t, the sender's sample of time t - applied_delay: base delay, jitter, variation and the time a lost or late sample was held [s]"},)js"
    R"js("lost":{"type":"boolean","description":"the sample the edge's base delay made due at t was lost, so an older one was held; always false in real time (DDS is reliable: a late sample shows as a larger applied_delay)"},)js"
    R"js("measured_latency":{"type":"number","description":"real time: one-way latency of the sample used, its arrival at the receiver minus its send stamp, both on the clock host's CLOCK_MONOTONIC [s]; absent in lockstep"})js"
    R"js(},"required":["t","applied_delay","lost"]})js";

const char* kConsensusSchema =
    R"js({"title":"consensus.Consensus","description":"Spread of the network at a written row","type":"object","properties":{)js"
    R"js("t":{"type":"number","description":"time [s]"},)js"
    R"js("spread":{"type":["number","null"],"description":"largest over the joints of max - min over the robots [rad]"},)js"
    R"js("checkpoint":{"type":"boolean","description":"t is one of output.checkpoints"})js"
    R"js(},"required":["t","spread","checkpoint"]})js";

// foxglove.Log, as Foxglove's schema names it (its Log panel shows these).
const char* kLogSchema =
    R"js({"title":"foxglove.Log","description":"A log message","type":"object","properties":{)js"
    R"js("timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}},)js"
    R"js("level":{"type":"integer","description":"0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal","oneOf":[{"const":0},{"const":1},{"const":2},{"const":3},{"const":4},{"const":5}]},)js"
    R"js("message":{"type":"string"},"name":{"type":"string"},"file":{"type":"string"},"line":{"type":"integer","minimum":0}}})js";

void append_double(std::string& out, double value) {
  if (!std::isfinite(value)) {  // JSON has no NaN or infinity
    out += "null";
    return;
  }
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);  // shortest exact
  out.append(buffer, result.ptr);
}

/// Whether a CSV cell is the text of a finite double (std::to_chars writes the others as nan,
/// -nan, inf, -inf); one pass, no lookup.
bool is_finite_text(std::string_view cell) {
  for (const char c : cell)
    if (c == 'n' || c == 'i') return false;
  return !cell.empty();
}

/// Whether a cell holds only what std::to_chars writes for a double.
bool is_number_text(std::string_view cell) {
  for (const char c : cell)
    if (!((c >= '0' && c <= '9') || c == '.' || c == 'e' || c == '-' || c == '+' || c == 'n' ||
          c == 'a' || c == 'i' || c == 'f'))
      return false;
  return !cell.empty();
}

/// The characters std::to_chars writes for a finite double: digits . e - +.
constexpr auto kNumberChar = [] {
  std::array<bool, 256> table{};
  for (const char c : std::string_view("0123456789.e-+"))
    table[static_cast<unsigned char>(c)] = true;
  return table;
}();

/// ,"key":[c0,c1,...] from CSV cells, each the shortest text of its double; nan and inf
/// (std::to_chars' spellings) become null.
void append_list(std::string& out, const char* key, const std::string_view* cells, int count) {
  out += ",\"";
  out += key;
  out += "\":[";
  for (int i = 0; i < count; ++i) {
    if (i) out.push_back(',');
    if (is_finite_text(cells[i]))
      out.append(cells[i]);
    else
      out += "null";
  }
  out.push_back(']');
}

double parse_cell(std::string_view cell, int robot_id, std::size_t column) {
  double value = 0.0;
  const auto [end, error] = std::from_chars(cell.data(), cell.data() + cell.size(), value);
  if (error != std::errc() || end != cell.data() + cell.size())
    throw std::invalid_argument("robot " + std::to_string(robot_id) + ": column " +
                                std::to_string(column + 1) + " of a CSV row is not a number: '" +
                                std::string(cell) + "'");
  return value;
}

}  // namespace

RunRecorder::RunRecorder(const Scenario& scenario, RunInfo info, const std::string& mcap_path,
                         LiveSink* live, McapOptions options)
    : scenario_(scenario), info_(std::move(info)), live_(live) {
  if (!mcap_path.empty()) mcap_ = std::make_unique<McapWriter>(mcap_path, options);
  auto add = [&](const std::string& topic, const std::string& schema_name,
                 const std::string& schema) {
    ChannelSpec c;
    c.id = std::uint16_t(channels_.size() + 1);
    c.topic = topic;
    c.schema_name = schema_name;
    c.schema = schema;
    if (mcap_) {
      const std::uint16_t schema_id = mcap_->add_schema(schema_name, "jsonschema", schema);
      if (mcap_->add_channel(schema_id, topic, "json") != c.id)
        throw std::logic_error("MCAP channel ids out of step");
    }
    channels_.push_back(c);
    return c.id;
  };
  const std::vector<RobotSetup> setups = resolve_robots(scenario);
  const std::string state_schema = robot_state_schema();
  for (const RobotSetup& setup : setups) {
    Robot r;
    r.id = setup.id;
    r.dof = setup.dof();
    r.parameters = setup.num_parameters();
    r.channel =
        add("/robot_" + std::to_string(setup.id) + "/state", "consensus.RobotState", state_schema);
    r.prefixes.push_back("{\"t\":");
    const char* keys[] = {"q", "qdot", "vhat", "tau", "ahat"};
    for (int group = 0; group < 5; ++group) {
      const int size = group < 4 ? r.dof : r.parameters;
      for (int k = 0; k < size; ++k)
        r.prefixes.push_back(k ? std::string(",")
                               : std::string(group ? "]," : ",") + "\"" + keys[group] + "\":[");
    }
    r.suffix = "]}";
    for (const std::string& p : r.prefixes) r.markup += p.size();
    r.markup += r.suffix.size();
    robots_.push_back(std::move(r));
  }
  for (const EdgeSpec& e : scenario.edges) {
    Edge edge;
    edge.from = e.from;
    edge.to = e.to;
    edge.delay_text = ",\"applied_delay\":" + format_double(e.delay) + ",\"lost\":false}";
    edge.channel = add("/edge/" + std::to_string(e.from) + "_to_" + std::to_string(e.to),
                       "consensus.EdgeSample",
                       info_.constant_edge_delays ? kSenderEdgeSchema : kReceiverEdgeSchema);
    robots_[std::size_t(scenario.robot_index(e.from))].out_edges.push_back(edges_.size());
    robots_[std::size_t(scenario.robot_index(e.to))].in_edges.push_back(edges_.size());
    edges_.push_back(edge);
  }
  consensus_channel_ = add("/consensus", "consensus.Consensus", kConsensusSchema);
  log_channel_ = add("/log", "foxglove.Log", kLogSchema);
  if (mcap_) {
    nlohmann::json hosts(info_.hosts);
    mcap_->add_metadata(
        "consensus.run",
        {{"scenario_name", scenario.name},
         {"scenario", scenario.source_text},
         {"scenario_hash", scenario_hash(scenario)},
         {"seed", "none: this scenario has no random element"},
         {"version", CONSENSUS_VERSION},
         {"writer", info_.writer},
         {"command_line", info_.command_line},
         {"hosts", hosts.dump()},
         {"robots", std::to_string(scenario.robots.size())},
         {"step_s", format_double(scenario.step)},
         {"steps", std::to_string(scenario.steps)},
         {"time_origin_ns",
          std::to_string(info_.log_clock == LogClock::Wall ? info_.wall_start_ns : 0)},
         {"log_clock", info_.log_clock == LogClock::Simulated
                           ? "simulated: log time = simulated time t, lockstep"
                           : "wall: log time = Unix time of the run's start + t, real time"}});
  }
}

RunRecorder::~RunRecorder() = default;

std::uint64_t RunRecorder::log_time(double t) const {
  const double ns = std::max(0.0, std::round(t * 1e9));
  return (info_.log_clock == LogClock::Wall ? info_.wall_start_ns : 0) + std::uint64_t(ns);
}

void RunRecorder::emit(std::uint16_t channel, double t, std::string_view json) {
  const std::uint64_t time = log_time(t);
  if (mcap_) mcap_->write_message(channel, time, time, json);
  if (live_) live_->publish(channels_[channel - 1], time, json);
}

void RunRecorder::robot_row(int robot_id, std::string_view csv_row) {
  const int index = scenario_.robot_index(robot_id);
  if (index < 0) throw std::invalid_argument("no robot " + std::to_string(robot_id));
  Robot& r = robots_[std::size_t(index)];
  const std::size_t expected = 1 + 4 * std::size_t(r.dof) + std::size_t(r.parameters);
  if (row_json(r, csv_row)) {
    const double t = parse_cell(csv_row.substr(0, r.cell_starts[1] - 1), robot_id, 0);
    emit(r.channel, t, json_);
    const std::string_view t_text = csv_row.substr(0, r.cell_starts[1] - 1);
    if (info_.constant_edge_delays)
      for (std::size_t e : r.out_edges) {  // the sample sent at this row, with the edge's delay
        json_.clear();
        json_ += "{\"t\":";
        json_.append(t_text);
        json_ += edges_[e].delay_text;
        emit(edges_[e].channel, t, json_);
      }
    std::vector<double> position(std::size_t(r.dof));
    for (int k = 0; k < r.dof; ++k) {
      const std::size_t start = r.cell_starts[std::size_t(k) + 1];
      const std::size_t end = r.cell_starts[std::size_t(k) + 2] - 1;
      position[std::size_t(k)] =
          parse_cell(csv_row.substr(start, end - start), robot_id, 1 + std::size_t(k));
    }
    r.pending.emplace_back(t, std::move(position));
    complete_rows();
    return;
  }
  // A row with nan or inf, or a malformed one: cell by cell, naming what is wrong.
  r.cells.clear();
  for (std::size_t at = 0;;) {
    const std::size_t comma = csv_row.find(',', at);
    r.cells.push_back(csv_row.substr(at, comma == std::string_view::npos ? comma : comma - at));
    if (comma == std::string_view::npos) break;
    at = comma + 1;
  }
  if (r.cells.size() != expected)
    throw std::invalid_argument("robot " + std::to_string(robot_id) + ": a CSV row of " +
                                std::to_string(r.cells.size()) + " values, expected " +
                                std::to_string(expected));
  // Cells go into the JSON verbatim: they must be numbers (or nan, inf).
  for (std::size_t c = 0; c < r.cells.size(); ++c)
    if (!is_number_text(r.cells[c]))
      parse_cell(r.cells[c], robot_id, c);  // throws, naming the column
  const double t = parse_cell(r.cells[0], robot_id, 0);
  const std::string_view* q = r.cells.data() + 1;
  const std::string_view* qdot = q + r.dof;
  const std::string_view* vhat = qdot + r.dof;
  const std::string_view* tau = vhat + r.dof;
  const std::string_view* ahat = tau + r.dof;
  json_.clear();
  json_ += "{\"t\":";
  json_.append(is_finite_text(r.cells[0]) ? r.cells[0] : "null");
  append_list(json_, "q", q, r.dof);
  bool known = true;  // a robot that reports positions only has no measured velocity
  for (int k = 0; k < r.dof; ++k)
    known = known && qdot[k].find('a') == std::string_view::npos;  // nan
  if (known) append_list(json_, "qdot", qdot, r.dof);
  append_list(json_, "vhat", vhat, r.dof);
  append_list(json_, "tau", tau, r.dof);
  append_list(json_, "ahat", ahat, r.parameters);
  json_.push_back('}');
  emit(r.channel, t, json_);
  if (info_.constant_edge_delays)
    for (std::size_t e : r.out_edges) {  // the sample sent at this row, with the edge's delay
      json_.clear();
      json_ += "{\"t\":";
      json_.append(r.cells[0]);
      json_ += edges_[e].delay_text;
      emit(edges_[e].channel, t, json_);
    }
  std::vector<double> position(std::size_t(r.dof));
  for (int k = 0; k < r.dof; ++k)
    position[std::size_t(k)] = parse_cell(q[k], robot_id, 1 + std::size_t(k));
  r.pending.emplace_back(t, std::move(position));
  complete_rows();
}

bool RunRecorder::row_json(Robot& r, std::string_view row) {
  const std::size_t columns = r.prefixes.size();
  json_.resize(row.size() + r.markup);
  char* out = json_.data();
  auto put = [&](const std::string& text) {
    std::memcpy(out, text.data(), text.size());
    out += text.size();
  };
  r.cell_starts.assign(std::size_t(r.dof) + 2, 0);
  std::size_t column = 0;
  put(r.prefixes[0]);
  // Cell by cell: its characters checked against a table (one load each), then copied whole.
  const char* const begin = row.data();
  const char* const end = begin + row.size();
  for (const char* cell = begin;;) {
    const char* c = cell;
    while (c != end && kNumberChar[static_cast<unsigned char>(*c)]) ++c;
    if (c == cell) return false;  // an empty cell, or one that does not start as a number
    std::memcpy(out, cell, std::size_t(c - cell));
    out += c - cell;
    if (c == end) break;
    if (*c != ',') return false;  // nan, inf or not a number
    if (++column == columns) return false;
    if (column < r.cell_starts.size()) r.cell_starts[column] = std::size_t(c - begin) + 1;
    put(r.prefixes[column]);
    cell = c + 1;
  }
  if (column + 1 != columns || r.dof < 1) return false;
  put(r.suffix);
  json_.resize(std::size_t(out - json_.data()));
  return true;
}

void RunRecorder::complete_rows() {
  while (true) {
    for (const Robot& r : robots_)
      if (r.pending.empty()) return;
    const double t = robots_[0].pending.front().first;
    const std::size_t dof = std::size_t(robots_[0].dof);
    const double value = spread(robots_.size(), dof, [&](std::size_t i, std::size_t k) {
      return robots_[i].pending.front().second[k];
    });
    bool checkpoint = false;
    for (double tc : scenario_.output.checkpoints)
      checkpoint =
          checkpoint || std::llround(tc / scenario_.step) == std::llround(t / scenario_.step);
    json_.clear();
    json_ += "{\"t\":";
    append_double(json_, t);
    json_ += ",\"spread\":";
    append_double(json_, value);
    json_ += checkpoint ? ",\"checkpoint\":true}" : ",\"checkpoint\":false}";
    emit(consensus_channel_, t, json_);
    for (Robot& r : robots_) r.pending.pop_front();
    time_reached_ = t;
    if (live_) live_->time(log_time(t));
  }
}

std::size_t RunRecorder::edge_index(int from, int to) const {
  const auto robot =
      std::find_if(robots_.begin(), robots_.end(), [&](const Robot& r) { return r.id == to; });
  if (robot != robots_.end())
    for (std::size_t e : robot->in_edges)
      if (edges_[e].from == from) return e;
  throw std::invalid_argument("no edge " + std::to_string(from) + " -> " + std::to_string(to));
}

void RunRecorder::edge_step(std::size_t edge, std::int64_t step, std::int64_t age, bool lost,
                            std::optional<std::int64_t> latency_ns) {
  const double t = double(step) * scenario_.step;
  if (step != step_text_of_) {
    step_text_.clear();
    append_double(step_text_, t);
    step_text_of_ = step;
  }
  // Ages are a few steps on a lab network: each age's text up to 2^16 steps is kept, an older
  // one is made each time.
  constexpr std::int64_t kAgeTexts = 1 << 16;
  std::string once;
  const std::string* delay = &once;
  if (age >= 0 && age < kAgeTexts) {
    if (std::size_t(age) >= age_texts_.size()) age_texts_.resize(std::size_t(age) + 1);
    std::string& text = age_texts_[std::size_t(age)];
    if (text.empty()) append_double(text, double(age) * scenario_.step);
    delay = &text;
  } else {
    append_double(once, double(age) * scenario_.step);
  }
  json_.clear();
  json_ += "{\"t\":";
  json_ += step_text_;
  json_ += ",\"applied_delay\":";
  json_ += *delay;
  json_ += lost ? ",\"lost\":true" : ",\"lost\":false";
  if (latency_ns) {
    json_ += ",\"measured_latency\":";
    append_double(json_, double(*latency_ns) / 1e9);
  }
  json_.push_back('}');
  emit(edges_.at(edge).channel, t, json_);
}

void RunRecorder::log(double t, LogLevel level, const std::string& message) {
  const std::uint64_t time = log_time(t);
  nlohmann::json j;
  j["timestamp"] = {{"sec", time / 1000000000u}, {"nsec", time % 1000000000u}};
  j["level"] = int(level);
  j["message"] = message;
  j["name"] = info_.writer;
  j["file"] = "";
  j["line"] = 0;
  emit(log_channel_, t, j.dump());
}

void RunRecorder::log_recorded(std::uint64_t log_time, std::string_view json) {
  if (mcap_) mcap_->write_message(log_channel_, log_time, log_time, json);
}

void RunRecorder::flush() {
  if (mcap_) mcap_->flush_chunk();
}

void RunRecorder::finish() {
  if (mcap_ && !mcap_->finished()) mcap_->finish();
}

}  // namespace consensus::recording
