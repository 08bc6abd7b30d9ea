#include "consensus/sweep/table.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>

#include "consensus/run/run_output.hpp"
#include "consensus/sweep/runner.hpp"

using consensus::run::format_double;
using consensus::run::write_text_file;

namespace fs = std::filesystem;

namespace consensus::sweep {

namespace {

nlohmann::json read_json(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded()) throw std::runtime_error(path.string() + " is not valid JSON");
  return j;
}

/// A YAML flow value as JSON: numbers as numbers, lists as arrays, the rest as text.
nlohmann::json yaml_to_json(const YAML::Node& node) {
  if (node.IsSequence()) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& item : node) a.push_back(yaml_to_json(item));
    return a;
  }
  if (node.IsMap()) {
    nlohmann::json o = nlohmann::json::object();
    for (const auto& e : node) o[e.first.as<std::string>()] = yaml_to_json(e.second);
    return o;
  }
  if (!node.IsScalar()) return nullptr;
  long long i = 0;
  double d = 0;
  bool b = false;
  if (YAML::convert<long long>::decode(node, i)) return i;
  if (YAML::convert<double>::decode(node, d)) return d;
  if (YAML::convert<bool>::decode(node, b)) return b;
  return node.Scalar();
}

/// RFC 4180: a field with a comma, quote or line break is quoted, its quotes doubled.
std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

std::string number(const nlohmann::json& value) {
  if (value.is_number_integer()) return std::to_string(value.get<long long>());
  if (value.is_number()) return format_double(value.get<double>());
  if (value.is_boolean()) return value.get<bool>() ? "1" : "0";
  return "";  // null, missing: an empty cell (NaN in pandas and MATLAB)
}

/// "spread_t1", "spread_t0.5": the spread at checkpoint t [s].
std::string spread_column(double t) { return "spread_t" + format_double(t); }

struct Row {
  std::int64_t index = 0;
  nlohmann::json point, summary;
};

}  // namespace

TableCounts write_tables(const SweepPlan& plan, const std::string& out) {
  TableCounts counts;
  std::vector<Row> rows;
  std::set<double> checkpoints;
  for (const Point& p : plan.points) {
    const fs::path dir = point_folder(out, p.index);
    if (!fs::exists(dir / "point.json")) {
      ++counts.missing;
      continue;
    }
    Row row;
    row.index = p.index;
    row.point = read_json(dir / "point.json");
    if (fs::exists(dir / "summary.json")) row.summary = read_json(dir / "summary.json");
    if (row.summary.contains("spread") && row.summary["spread"].is_array())
      for (const auto& c : row.summary["spread"]) checkpoints.insert(c.value("t", 0.0));
    rows.push_back(std::move(row));
  }

  // Columns: index, the axes, status, the chosen metrics, failure (last: free text).
  std::vector<std::string> header = {"index"};
  for (const Axis& a : plan.axes) header.push_back(a.key);
  header.push_back("status");
  for (const std::string& m : plan.metrics) {
    if (m == "spread")
      for (double t : checkpoints) header.push_back(spread_column(t));
    else
      header.push_back(m);
  }
  header.push_back("failure");

  std::string csv;
  for (std::size_t c = 0; c < header.size(); ++c) csv += (c ? "," : "") + csv_field(header[c]);
  csv += "\n";
  nlohmann::json points = nlohmann::json::array();
  for (const Row& row : rows) {
    const Point& p = plan.points[std::size_t(row.index)];
    const nlohmann::json& s = row.summary;
    const std::string status = row.point.value("status", "");
    const bool converged =
        status == "completed" && s.contains("convergence_time") && !s["convergence_time"].is_null();
    ++counts.rows;
    if (converged) ++counts.converged;
    if (status != "completed") ++counts.failed;
    auto metric = [&](const std::string& name) -> nlohmann::json {
      if (name == "converged") return converged;
      if (name == "wall_s") return row.point.value("wall_s", 0.0);
      if (name == "patch_held" && s.contains(name)) return s[name].get<bool>();
      return s.contains(name) ? s[name] : nlohmann::json();
    };
    std::map<double, nlohmann::json> spread;
    if (s.contains("spread") && s["spread"].is_array())
      for (const auto& c : s["spread"]) spread[c.value("t", 0.0)] = c["spread"];

    std::vector<std::string> cells = {std::to_string(row.index)};
    nlohmann::json entry;
    entry["index"] = row.index;
    entry["folder"] = "points/" + std::to_string(row.index);
    nlohmann::json values = nlohmann::json::object();
    for (std::size_t a = 0; a < plan.axes.size(); ++a) {
      cells.push_back(csv_field(plan.value(p, a)));
      values[plan.axes[a].key] = yaml_to_json(YAML::Load(plan.value(p, a)));
    }
    entry["values"] = values;
    cells.push_back(status);
    entry["status"] = status;
    for (const std::string& m : plan.metrics) {
      if (m == "spread") {
        nlohmann::json list = nlohmann::json::array();
        for (double t : checkpoints) {
          const auto found = spread.find(t);
          cells.push_back(found == spread.end() ? "" : number(found->second));
          if (found != spread.end()) list.push_back({{"t", t}, {"spread", found->second}});
        }
        entry["spread"] = list;
        continue;
      }
      const nlohmann::json v = metric(m);
      cells.push_back(m == "wall_s" ? [&] {
        char b[32];
        std::snprintf(b, sizeof b, "%.3f", v.get<double>());
        return std::string(b);
      }()
                                    : number(v));
      entry[m] = v;
    }
    const std::string failure = row.point.value("failure", "");
    cells.push_back(csv_field(failure));
    entry["failure"] = failure;
    for (std::size_t c = 0; c < cells.size(); ++c) csv += (c ? "," : "") + cells[c];
    csv += "\n";
    points.push_back(entry);
  }

  nlohmann::json j;
  j["sweep"] = plan.name;
  j["description"] = plan.description;
  j["file"] = plan.file;
  j["base"] = plan.base;
  j["mode"] = plan.mode;
  nlohmann::json axes = nlohmann::json::array();
  for (const Axis& a : plan.axes) axes.push_back({{"key", a.key}, {"draw", draw_name(a.draw)}});
  j["axes"] = axes;
  j["metrics"] = plan.metrics;
  j["planned"] = plan.points.size();
  j["finished"] = counts.rows;
  j["converged"] = counts.converged;
  j["failed"] = counts.failed;
  j["points"] = points;

  for (const auto& [name, text] :
       {std::pair<std::string, std::string>{"sweep.csv", csv}, {"sweep.json", j.dump(1) + "\n"}}) {
    const fs::path target = fs::path(out) / name;
    const std::string staging = target.string() + ".partial";
    write_text_file(staging, text);
    fs::rename(staging, target);
  }
  return counts;
}

}  // namespace consensus::sweep
