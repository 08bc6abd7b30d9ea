#include "consensus/sweep/sweep_file.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <regex>
#include <set>
#include <sstream>

#include "consensus/run/run_output.hpp"
#include "consensus/sweep/subprocess.hpp"

using consensus::run::format_double;
using consensus::scenario::load_scenario_string;
using consensus::scenario::scenario_schema;
using consensus::scenario::ScenarioError;
using consensus::scenario::schema_markdown;
using consensus::scenario::SchemaField;

namespace fs = std::filesystem;

namespace consensus::sweep {

const char* draw_name(Draw draw) {
  switch (draw) {
    case Draw::List:
      return "list";
    case Draw::Range:
      return "range";
    case Draw::Uniform:
      return "uniform";
    case Draw::Normal:
      return "normal";
  }
  return "?";
}

const std::vector<std::string>& metric_names() {
  static const std::vector<std::string> names = {
      "converged",   "convergence_time", "final_spread", "spread",     "peak_torque",
      "patch_ratio", "patch_held",       "retractions",  "final_time", "wall_s"};
  return names;
}

const std::vector<SchemaField>& sweep_schema() {
  static const std::vector<SchemaField> table = {
      {"(top level)", "scenario", "path, name or mapping", "required",
       "Base scenario: a file relative to the sweep file, a shipped scenario's name "
       "(`paper-case2-T0.02`), or `{generate: {...}}` for a graph made by make-scenario."},
      {"(top level)", "name", "string", "the file's stem", "Name of the sweep; used in reports."},
      {"(top level)", "description", "string", "\"\"", "Free text."},
      {"(top level)", "mode", "grid | random", "grid",
       "grid: every combination of the axes' values; random: `samples` points, each random "
       "axis drawn once per sample, crossed with every combination of the other axes."},
      {"(top level)", "samples", "integer >= 1", "required for random draws",
       "random mode: points per combination of the list and range axes; grid mode: draws of a "
       "random axis that gives no `samples` of its own."},
      {"(top level)", "seed", "integer", "none",
       "Seed of every random axis without its own `seed`."},
      {"(top level)", "axes", "mapping", "required",
       "Scenario key path -> values, see `axes`. Key paths are those of the scenario schema "
       "(`graph.delay`, `controller.K`, `robots[2].q0`, `robots[0].links[1].mass`, "
       "`graph.edges[3].delay`), list indices from 0; `generate.<option>` varies a generated "
       "graph."},
      {"(top level)", "set", "mapping", "none",
       "Scenario key path -> one value, applied to every point before the axes (not a column): "
       "`{control.mode: sampled}`."},
      {"(top level)", "metrics", "list", "all",
       "Table columns after the axes, any of: converged, convergence_time, final_spread, "
       "spread (one column per checkpoint), peak_torque, patch_ratio, patch_held, retractions, "
       "final_time, wall_s."},
      {"(top level)", "ignore_check", "bool", "false",
       "Run points the pre-flight check refuses (otherwise each is a row with the refusal)."},
      {"axes", "KEY.PATH", "list", "-", "The values themselves: `[0.02, 0.1]`."},
      {"axes", "KEY.PATH", "mapping {range: [from, to, step]}", "-",
       "from, from + step, ... up to and including `to` (within 1e-9 of a step); numbers are "
       "rounded to 12 significant digits so 0.1 + 0.2 stays 0.3."},
      {"axes", "KEY.PATH", "mapping {uniform: [lo, hi], seed}", "-",
       "Random draws in [lo, hi) (integers in [lo, hi] for an integer key), `samples` of them."},
      {"axes", "KEY.PATH", "mapping {normal: [mean, sd], seed}", "-",
       "Random draws from a normal distribution, `samples` of them."},
      {"random axis", "seed", "integer", "the top-level seed",
       "Seed of this axis's draws (64-bit Mersenne Twister; same seed, same values on every "
       "machine)."},
      {"random axis", "samples", "integer >= 1", "the top-level samples",
       "grid mode: how many draws this axis contributes."},
      {"random axis", "quantum", "number > 0", "none",
       "Round each draw to a multiple of this (a delay to whole steps: the step)."},
      {"generate", "robots", "integer >= 2", "required",
       "make-scenario --robots: N two-link arms."},
      {"generate", "seed", "integer", "1", "make-scenario --seed: masses, lengths, q0, graph."},
      {"generate", "horizon", "number > 0", "3", "make-scenario --horizon [s]."},
      {"generate", "step", "number > 0", "0.001", "make-scenario --step [s]."},
      {"generate", "chords", "integer >= 0", "N/2",
       "make-scenario --chords: edges beyond the ring."},
      {"generate", "delays", "list of integers", "[0, 5, 13, 40]",
       "make-scenario --delays: edge delays in steps, drawn per edge."},
      {"generate", "every", "integer >= 1", "10", "make-scenario --every: CSV row interval."},
      {"generate", "name", "string", "generated-N<N>-s<seed>", "make-scenario --name."},
  };
  return table;
}

std::string sweep_schema_markdown() { return schema_markdown(sweep_schema()); }

namespace {

/// What kind of value a scenario key takes, read off its schema type.
enum class Kind { Number, Integer, Boolean, Choice, Text, NumberOrList, List, Mapping, Mappings };

struct KeyType {
  Kind kind = Kind::Text;
  std::string schema_type;
  std::vector<std::string> choices;
};

KeyType key_type(const std::string& type) {
  KeyType t;
  t.schema_type = type;
  auto starts = [&](const char* prefix) { return type.rfind(prefix, 0) == 0; };
  if (starts("number or list")) {
    t.kind = Kind::NumberOrList;
  } else if (starts("number")) {
    t.kind = Kind::Number;
  } else if (starts("integer") || starts("robot id")) {
    t.kind = Kind::Integer;
  } else if (starts("bool")) {
    t.kind = Kind::Boolean;
  } else if (starts("list of mappings")) {
    t.kind = Kind::Mappings;
  } else if (starts("list")) {
    t.kind = Kind::List;
  } else if (starts("mapping")) {
    t.kind = Kind::Mapping;
  } else if (type.find(" | ") != std::string::npos) {
    t.kind = Kind::Choice;
    std::string rest = type;
    for (std::size_t bar; (bar = rest.find(" | ")) != std::string::npos;
         rest = rest.substr(bar + 3))
      t.choices.push_back(rest.substr(0, bar));
    t.choices.push_back(rest);
  }
  return t;
}

const char* kind_words(Kind kind) {
  switch (kind) {
    case Kind::Number:
      return "a number";
    case Kind::Integer:
      return "an integer";
    case Kind::Boolean:
      return "true or false";
    case Kind::Choice:
      return "one of the choices";
    case Kind::Text:
      return "a string";
    case Kind::NumberOrList:
      return "a number or a list of numbers";
    case Kind::List:
      return "a list";
    case Kind::Mapping:
      return "a mapping";
    case Kind::Mappings:
      return "a list of mappings";
  }
  return "?";
}

/// One step of a key path: `robots[2]` is {"robots", 2}, `delay` is {"delay", -1}.
struct Segment {
  std::string name;
  long index = -1;
};

struct Context {
  std::string file;
};

[[noreturn]] void fail(const Context& ctx, const YAML::Node& node, const std::string& field,
                       const std::string& problem) {
  const YAML::Mark mark = node.IsDefined() ? node.Mark() : YAML::Mark::null_mark();
  throw SweepFileError(ctx.file, mark.line >= 0 ? mark.line + 1 : 0,
                       mark.column >= 0 ? mark.column + 1 : 0, field, problem);
}
[[noreturn]] void fail_at(const Context& ctx, int line, int column, const std::string& field,
                          const std::string& problem) {
  throw SweepFileError(ctx.file, line, column, field, problem);
}

const SchemaField* find_field(const std::vector<SchemaField>& table, const std::string& section,
                              const std::string& key) {
  for (const SchemaField& f : table)
    if (f.section == section && f.key == key) return &f;
  return nullptr;
}

std::string keys_of(const std::vector<SchemaField>& table, const std::string& section) {
  std::set<std::string> keys;
  for (const SchemaField& f : table)
    if (f.section == section) keys.insert(f.key);
  std::string text;
  for (const std::string& k : keys) text += (text.empty() ? "" : ", ") + k;
  return text;
}

/// A key path resolved against the scenario schema: its segments and the leaf's type.
struct KeyPath {
  std::vector<Segment> segments;
  KeyType type;
  bool generate = false;  ///< `generate.<option>`: an option of the graph generator
};

/// Parses `path` and walks it through the schema: each segment must be a key of the section
/// its parent opens, [i] only on lists of mappings (or, last, on a list: one element).
KeyPath resolve_key_path(const Context& ctx, const YAML::Node& where, const std::string& path,
                         bool generated_base) {
  static const std::regex segment_re(R"(([A-Za-z_][A-Za-z0-9_]*)(\[([0-9]+)\])?)");
  KeyPath result;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = path.find('.', start);
    const std::string part = path.substr(start, dot == std::string::npos ? dot : dot - start);
    std::smatch m;
    if (!std::regex_match(part, m, segment_re))
      fail(ctx, where, path,
           "not a key path (expected names joined by '.', list items as name[index], e.g. "
           "graph.delay or robots[2].q0)");
    if (m[3].matched && m[3].length() > 9) fail(ctx, where, path, "list index too large");
    Segment s{m[1].str(), m[3].matched ? std::stol(m[3].str()) : -1};
    result.segments.push_back(s);
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  if (result.segments.front().name == "generate" && result.segments.front().index < 0) {
    if (!generated_base)
      fail(ctx, where, path, "generate.* axes need a generated base (scenario: {generate: ...})");
    if (result.segments.size() != 2 || result.segments[1].index >= 0)
      fail(ctx, where, path, "expected generate.<option>");
    const SchemaField* f = find_field(sweep_schema(), "generate", result.segments[1].name);
    if (!f)
      fail(ctx, where, path,
           "unknown make-scenario option (allowed: " + keys_of(sweep_schema(), "generate") + ")");
    result.generate = true;
    result.type = key_type(f->type);
    if (result.segments[1].name == "delays") result.type.kind = Kind::List;
    return result;
  }
  const std::vector<SchemaField>& schema = scenario_schema();
  std::string section = "(top level)", walked;
  for (std::size_t i = 0; i < result.segments.size(); ++i) {
    const Segment& s = result.segments[i];
    const bool last = i + 1 == result.segments.size();
    const SchemaField* f = find_field(schema, section, s.name);
    const std::string here = walked.empty() ? s.name : walked + "." + s.name;
    if (!f)
      fail(ctx, where, path,
           "unknown key '" + s.name + "' in " +
               (section == "(top level)" ? std::string("the scenario's top level")
                                         : "`" + section + "`") +
               " (the scenario schema allows: " + keys_of(schema, section) +
               "; see consensus-sim --schema)");
    if (section == "robots[]" && s.name == "controller" && !last &&
        result.segments[i + 1].name == "alpha")
      fail(ctx, where, path, "alpha is shared by all robots: use controller.alpha");
    const KeyType type = key_type(f->type);
    walked = here + (s.index >= 0 ? "[" + std::to_string(s.index) + "]" : "");
    // An item of a list whose items have their own section (graph.edges[3] -> `edges[]`; an
    // edge may also be a "j -> i" string in the base, which apply() then names).
    const bool items_have_keys = s.index >= 0 && !keys_of(schema, s.name + "[]").empty();
    if (last && items_have_keys)
      fail(ctx, where, path,
           "'" + walked + "' is a mapping: name one of its keys (" +
               keys_of(schema, s.name + "[]") + ")");
    if (last) {
      result.type = type;
      if (s.index >= 0) {  // one element of a list of numbers
        if (type.kind != Kind::List && type.kind != Kind::NumberOrList)
          fail(ctx, where, path, "'" + s.name + "' is not a list (schema: " + f->type + ")");
        result.type = KeyType{Kind::Number, "number (an element of " + f->type + ")", {}};
      }
      return result;
    }
    if (type.kind == Kind::Mappings || items_have_keys) {
      if (s.index < 0)
        fail(ctx, where, path, "'" + s.name + "' is a list: name one item, e.g. " + s.name + "[0]");
      section = s.name + "[]";
    } else if (type.kind == Kind::Mapping) {
      if (s.index >= 0) fail(ctx, where, path, "'" + s.name + "' is a mapping, not a list");
      section = s.name;
    } else {
      fail(ctx, where, path, "'" + here + "' is " + f->type + ": it has no keys below it");
    }
  }
  return result;  // not reached: the loop returns at the last segment
}

/// Refuses a value whose YAML shape does not fit the key's schema type.
void check_value(const Context& ctx, const YAML::Node& value, const std::string& path,
                 const KeyType& type) {
  auto wrong = [&] {
    std::string got = value.IsScalar()     ? "'" + value.Scalar() + "'"
                      : value.IsSequence() ? std::string("a list")
                      : value.IsMap()      ? std::string("a mapping")
                                           : std::string("nothing");
    fail(ctx, value, path,
         std::string("expected ") + kind_words(type.kind) + " (schema: " + type.schema_type +
             "), got " + got);
  };
  auto is_number = [](const YAML::Node& n) {
    double d = 0;
    return n.IsScalar() && YAML::convert<double>::decode(n, d) && std::isfinite(d);
  };
  auto is_integer = [](const YAML::Node& n) {
    long long v = 0;
    return n.IsScalar() && YAML::convert<long long>::decode(n, v);
  };
  switch (type.kind) {
    case Kind::Number:
      if (!is_number(value)) wrong();
      break;
    case Kind::Integer:
      if (!is_integer(value)) wrong();
      break;
    case Kind::Boolean: {
      bool b = false;
      if (!value.IsScalar() || !YAML::convert<bool>::decode(value, b)) wrong();
      break;
    }
    case Kind::Choice:
      if (!value.IsScalar() ||
          std::find(type.choices.begin(), type.choices.end(), value.Scalar()) == type.choices.end())
        wrong();
      break;
    case Kind::Text:
      if (!value.IsScalar()) wrong();
      break;
    case Kind::NumberOrList:
      if (value.IsSequence()) {
        for (const auto& item : value)
          if (!is_number(item)) fail(ctx, item, path, "expected a number in the list");
      } else if (!is_number(value)) {
        wrong();
      }
      break;
    case Kind::List:
      if (!value.IsSequence()) wrong();
      break;
    case Kind::Mapping:
      if (!value.IsMap()) wrong();
      break;
    case Kind::Mappings:
      if (!value.IsSequence()) wrong();
      break;
  }
}

std::string flow_text(const YAML::Node& node) {
  YAML::Emitter out;
  out << YAML::Flow << node;
  return out.c_str();
}

/// 12 significant digits: a range's from + i step lands on 0.3, not 0.30000000000000004.
double clean(double value) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.12g", value);
  return std::strtod(buffer, nullptr);
}

std::string number_text(double value, bool integer) {
  if (integer) return std::to_string(std::llround(value));
  std::string text = format_double(value);
  // Keep it a YAML float (1 -> 1.0) so the value reads back as the same type it was drawn as.
  if (text.find_first_of(".eEn") == std::string::npos) text += ".0";
  return text;
}

/// The deterministic draws of one random axis: 64-bit Mersenne Twister (fully specified by the
/// C++ standard) turned into doubles here, not by std::*_distribution, whose algorithms differ
/// between standard libraries.
class Draws {
 public:
  explicit Draws(std::uint64_t seed) : engine_(seed) {}
  double unit() { return double(engine_() >> 11) * 0x1.0p-53; }  ///< [0, 1)
  double normal() {                  // Box-Muller, cosine branch only: one normal per two uniforms
    const double u1 = 1.0 - unit();  // (0, 1]
    const double u2 = unit();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }

 private:
  std::mt19937_64 engine_;
};

struct RawAxis {
  Axis axis;
  KeyPath path;
  std::vector<YAML::Node> value_nodes;  ///< List/Range: where each value was written
  YAML::Node node;
};

/// A mapping read against one section of the sweep schema: unknown keys are errors.
void check_keys(const Context& ctx, const YAML::Node& node, const std::string& section,
                const std::string& path) {
  if (!node.IsMap()) fail(ctx, node, path, "expected a mapping");
  std::set<std::string> seen;
  for (const auto& entry : node) {
    if (!entry.first.IsScalar()) fail(ctx, entry.first, path, "a key must be a plain name");
    const std::string key = entry.first.Scalar();
    if (!seen.insert(key).second) fail(ctx, entry.first, path + key, "given twice");
    if (!find_field(sweep_schema(), section, key))
      fail(ctx, entry.first, path + key,
           "unknown key (allowed: " + keys_of(sweep_schema(), section) + ")");
  }
}

std::int64_t read_integer(const Context& ctx, const YAML::Node& node, const std::string& field) {
  long long v = 0;
  if (!node.IsScalar() || !YAML::convert<long long>::decode(node, v))
    fail(ctx, node, field, "expected an integer");
  return v;
}
double read_number(const Context& ctx, const YAML::Node& node, const std::string& field) {
  double v = 0;
  if (!node.IsScalar() || !YAML::convert<double>::decode(node, v) || !std::isfinite(v))
    fail(ctx, node, field, "expected a number");
  return v;
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// Sets `path` in `root` to `value`, creating missing mappings on the way.
void apply(YAML::Node& root, const KeyPath& path, const YAML::Node& value) {
  YAML::Node node = root;
  std::string walked;
  for (std::size_t i = 0; i < path.segments.size(); ++i) {
    const Segment& s = path.segments[i];
    const bool last = i + 1 == path.segments.size();
    walked += (walked.empty() ? "" : ".") + s.name;
    if (last && s.index < 0) {
      node[s.name] = value;
      return;
    }
    if (s.index < 0) {
      if (!node[s.name] || node[s.name].IsNull()) node[s.name] = YAML::Node(YAML::NodeType::Map);
      if (!node[s.name].IsMap())
        throw std::runtime_error(walked + " is not a mapping in the base scenario");
      node.reset(node[s.name]);
      continue;
    }
    const YAML::Node list = node[s.name];
    if (!list || !list.IsSequence())
      throw std::runtime_error("the base scenario has no list '" + walked + "'");
    if (std::size_t(s.index) >= list.size())
      throw std::runtime_error("the base scenario's " + walked + " has " +
                               std::to_string(list.size()) + " items (indices 0.." +
                               std::to_string(long(list.size()) - 1) + ")");
    walked += "[" + std::to_string(s.index) + "]";
    if (last) {
      node[s.name][std::size_t(s.index)] = value;
      return;
    }
    if (!list[std::size_t(s.index)].IsMap())
      throw std::runtime_error(walked +
                               " is not a mapping in the base scenario (an edge written as "
                               "\"j -> i\" has no keys: write it as {from, to, ...})");
    node.reset(node[s.name][std::size_t(s.index)]);
  }
}

/// make-scenario's command line for the generate options.
std::vector<std::string> generator_argv(const std::string& program,
                                        const std::map<std::string, YAML::Node>& options) {
  std::vector<std::string> argv = {program};
  for (const auto& [key, value] : options) {
    argv.push_back("--" + key);
    if (key == "delays" && value.IsSequence()) {
      std::string joined;
      for (const auto& d : value) joined += (joined.empty() ? "" : ",") + d.Scalar();
      argv.push_back(joined);
    } else {
      argv.push_back(value.Scalar());
    }
  }
  argv.push_back("--out");
  argv.push_back("-");
  return argv;
}

}  // namespace

SweepPlan load_sweep_file(const std::string& path, const LoadOptions& options) {
  Context ctx{path};
  SweepPlan plan;
  plan.file = path;
  plan.max_steps = options.max_steps;
  try {
    plan.text = read_text_file(path);
  } catch (const std::exception&) {
    throw SweepFileError(path, 0, 0, "", "cannot read the sweep file");
  }
  YAML::Node root;
  try {
    root = YAML::Load(plan.text);
  } catch (const YAML::Exception& e) {
    throw SweepFileError(path, e.mark.line + 1, e.mark.column + 1, "", e.msg);
  }
  if (!root.IsMap()) fail(ctx, root, "", "a sweep file is a mapping (scenario, axes, ...)");
  check_keys(ctx, root, "(top level)", "");
  auto text_of = [&](const char* key, const std::string& fallback) {
    if (!root[key]) return fallback;
    if (!root[key].IsScalar()) fail(ctx, root[key], key, "expected a string");
    return root[key].Scalar();
  };
  plan.name = text_of("name", fs::path(path).stem().string());
  plan.description = text_of("description", "");
  if (root["ignore_check"]) {
    bool b = false;
    if (!root["ignore_check"].IsScalar() || !YAML::convert<bool>::decode(root["ignore_check"], b))
      fail(ctx, root["ignore_check"], "ignore_check", "expected true or false");
    plan.ignore_check = b;
  }
  plan.mode = text_of("mode", "grid");
  if (plan.mode != "grid" && plan.mode != "random")
    fail(ctx, root["mode"], "mode", "must be 'grid' or 'random', got '" + plan.mode + "'");
  plan.samples = root["samples"] ? read_integer(ctx, root["samples"], "samples") : 0;
  if (root["samples"] && plan.samples < 1)
    fail(ctx, root["samples"], "samples", "must be at least 1");
  if (plan.mode == "random" && !root["samples"])
    fail(ctx, root["mode"], "samples", "mode: random needs samples: N (points per combination)");
  const bool has_top_seed = bool(root["seed"]);
  const std::int64_t top_seed = has_top_seed ? read_integer(ctx, root["seed"], "seed") : 0;

  // The base scenario: a file, a shipped scenario's name, or a generated graph.
  const YAML::Node scenario = root["scenario"];
  if (!scenario) fail(ctx, root, "scenario", "missing (required)");
  std::string base_file;
  std::map<std::string, YAML::Node> generate;  // make-scenario options, by name
  const bool generated = scenario.IsMap();
  if (generated) {
    if (scenario.size() != 1 || !scenario["generate"])
      fail(ctx, scenario, "scenario",
           "a mapping here must be {generate: {robots: N, ...}} (a graph made by make-scenario)");
    const YAML::Node g = scenario["generate"];
    check_keys(ctx, g, "generate", "scenario.generate.");
    for (const auto& entry : g) {
      const std::string key = entry.first.as<std::string>();
      KeyType type = key_type(find_field(sweep_schema(), "generate", key)->type);
      if (key == "delays" && entry.second.IsScalar()) type.kind = Kind::Text;  // "0,5,13"
      check_value(ctx, entry.second, "scenario.generate." + key, type);
      generate[key] = entry.second;
    }
    if (!generate.count("robots")) fail(ctx, g, "scenario.generate.robots", "missing (required)");
    if (options.make_scenario.empty())
      fail(ctx, scenario, "scenario.generate",
           "make-scenario was not found next to consensus-sweep");
    plan.base = "make-scenario";
  } else if (scenario.IsScalar()) {
    const std::string name = scenario.Scalar();
    const fs::path beside = fs::path(path).parent_path() / name;
    std::vector<std::string> tried = {beside.string()};
    if (fs::is_regular_file(beside)) base_file = beside.string();
    if (base_file.empty() && name.find('/') == std::string::npos) {
      for (const std::string& dir : options.scenario_dirs)
        for (const std::string& candidate : {name, name + ".yaml"}) {
          const fs::path shipped = fs::path(dir) / candidate;
          tried.push_back(shipped.string());
          if (base_file.empty() && fs::is_regular_file(shipped)) base_file = shipped.string();
        }
    }
    if (base_file.empty()) {
      std::string list;
      for (const std::string& t : tried) list += (list.empty() ? "" : ", ") + t;
      fail(ctx, scenario, "scenario",
           "no scenario file '" + name +
               "' (not next to the sweep file, not a shipped "
               "scenario; looked for " +
               list + ")");
    }
    plan.base = base_file;
  } else {
    fail(ctx, scenario, "scenario", "expected a file, a scenario name or {generate: {...}}");
  }

  // Axes.
  const YAML::Node axes = root["axes"];
  if (!axes) fail(ctx, root, "axes", "missing (required)");
  if (!axes.IsMap()) fail(ctx, axes, "axes", "expected a mapping of key path -> values");
  if (axes.size() == 0) fail(ctx, axes, "axes", "no axes: a sweep needs at least one");
  std::vector<RawAxis> raw;
  std::set<std::string> keys_seen;
  for (const auto& entry : axes) {
    RawAxis r;
    if (!entry.first.IsScalar()) fail(ctx, entry.first, "axes", "a key path must be a plain name");
    const std::string key = entry.first.Scalar();
    if (!keys_seen.insert(key).second) fail(ctx, entry.first, key, "axis given twice");
    r.axis.key = key;
    r.axis.line = entry.first.Mark().line + 1;
    r.axis.column = entry.first.Mark().column + 1;
    r.path = resolve_key_path(ctx, entry.first, key, generated);
    r.node = entry.second;
    const YAML::Node spec = entry.second;
    const bool integer = r.path.type.kind == Kind::Integer;
    if (spec.IsSequence()) {
      r.axis.draw = Draw::List;
      if (spec.size() == 0) fail(ctx, spec, key, "empty axis: give at least one value");
      for (const auto& item : spec) {
        check_value(ctx, item, key, r.path.type);
        r.axis.values.push_back(flow_text(item));
        r.value_nodes.push_back(item);
      }
    } else if (spec.IsMap()) {
      std::string draw;
      for (const auto& e : spec) {
        if (!e.first.IsScalar()) fail(ctx, e.first, key, "a key must be a plain name");
        const std::string k = e.first.Scalar();
        const bool is_draw = k == "range" || k == "uniform" || k == "normal";
        if (is_draw && !draw.empty())
          fail(ctx, e.first, key + "." + k, "an axis has one of range, uniform or normal");
        if (is_draw)
          draw = k;
        else if (k != "seed" && k != "samples" && k != "quantum")
          fail(ctx, e.first, key + "." + k,
               "unknown key (allowed: range, uniform, normal, seed, samples, quantum)");
      }
      if (draw.empty())
        fail(ctx, spec, key, "expected a list of values or {range | uniform | normal: ...}");
      const bool numeric =
          r.path.type.kind == Kind::Number || integer || r.path.type.kind == Kind::NumberOrList;
      if (!numeric)
        fail(ctx, spec, key,
             draw + " needs a numeric key; " + key + " is " + r.path.type.schema_type +
                 " (list its values instead)");
      const YAML::Node args = spec[draw];
      if (!args.IsSequence() || args.size() != (draw == "range" ? 3u : 2u))
        fail(ctx, args, key + "." + draw,
             draw == "range"     ? "expected [from, to, step]"
             : draw == "uniform" ? "expected [lo, hi]"
                                 : "expected [mean, sd]");
      const double a = read_number(ctx, args[0], key + "." + draw + "[0]");
      const double b = read_number(ctx, args[1], key + "." + draw + "[1]");
      if (draw == "range") {
        if (spec["seed"] || spec["samples"] || spec["quantum"])
          fail(ctx, spec, key, "a range takes no seed, samples or quantum");
        const double step = read_number(ctx, args[2], key + ".range[2]");
        if (step == 0.0 || (b - a) / step < -1e-9)
          fail(ctx, args, key + ".range",
               "empty axis: no values from " + format_double(a) + " to " + format_double(b) +
                   " in steps of " + format_double(step));
        const double span = (b - a) / step;
        if (span > 1e6) fail(ctx, args, key + ".range", "more than a million values");
        const auto count = std::int64_t(std::floor(span + 1e-9)) + 1;
        r.axis.draw = Draw::Range;
        for (std::int64_t i = 0; i < count; ++i) {
          const double v = clean(a + double(i) * step);
          if (integer && v != std::round(v))
            fail(ctx, args, key + ".range",
                 key + " takes integers, the range gives " + format_double(v));
          r.axis.values.push_back(number_text(v, integer));
          r.value_nodes.push_back(args);
        }
      } else {
        r.axis.draw = draw == "uniform" ? Draw::Uniform : Draw::Normal;
        if (draw == "uniform" && !(b > a)) fail(ctx, args, key + ".uniform", "needs lo < hi");
        if (draw == "normal" && !(b >= 0.0))
          fail(ctx, args, key + ".normal", "the standard deviation must not be negative");
        if (!spec["seed"] && !has_top_seed)
          fail(ctx, entry.first, key,
               "a random axis needs a seed: add seed: N to the axis (or to the sweep)");
        const std::int64_t seed =
            spec["seed"] ? read_integer(ctx, spec["seed"], key + ".seed") : top_seed;
        std::int64_t samples = plan.samples;
        if (spec["samples"]) {
          if (plan.mode == "random")
            fail(ctx, spec["samples"], key + ".samples",
                 "in random mode every random axis has the sweep's samples");
          samples = read_integer(ctx, spec["samples"], key + ".samples");
          if (samples < 1) fail(ctx, spec["samples"], key + ".samples", "must be at least 1");
        }
        if (samples < 1)
          fail(ctx, entry.first, key, "how many draws? add samples: N to the axis or the sweep");
        double quantum = 0.0;
        if (spec["quantum"]) {
          quantum = read_number(ctx, spec["quantum"], key + ".quantum");
          if (!(quantum > 0.0)) fail(ctx, spec["quantum"], key + ".quantum", "must be positive");
        }
        Draws draws_of_axis{std::uint64_t(seed)};
        for (std::int64_t s = 0; s < samples; ++s) {
          double v = draw == "uniform"
                         ? (integer ? a + std::floor(draws_of_axis.unit() * (b - a + 1.0))
                                    : a + (b - a) * draws_of_axis.unit())
                         : a + b * draws_of_axis.normal();
          if (quantum > 0.0) v = clean(std::round(v / quantum) * quantum);
          r.axis.values.push_back(number_text(v, integer));
        }
      }
    } else {
      fail(ctx, spec, key,
           "expected a list of values or {range | uniform | normal: ...} (a single value "
           "belongs in the base scenario, or write [value])");
    }
    raw.push_back(r);
    plan.axes.push_back(r.axis);
  }

  // Fixed overrides: key path -> one value, checked like an axis's values.
  std::vector<std::pair<KeyPath, std::string>> fixed;
  std::vector<YAML::Node> fixed_nodes;
  if (root["set"]) {
    const YAML::Node set = root["set"];
    if (!set.IsMap()) fail(ctx, set, "set", "expected a mapping of key path -> value");
    for (const auto& entry : set) {
      if (!entry.first.IsScalar()) fail(ctx, entry.first, "set", "a key path must be a plain name");
      const std::string key = entry.first.Scalar();
      if (keys_seen.count(key)) fail(ctx, entry.first, key, "both set and an axis");
      const KeyPath kp = resolve_key_path(ctx, entry.first, key, generated);
      if (kp.generate) fail(ctx, entry.first, key, "generator options go in scenario.generate");
      check_value(ctx, entry.second, key, kp.type);
      fixed.emplace_back(kp, flow_text(entry.second));
      fixed_nodes.push_back(entry.second);
    }
  }
  auto apply_fixed = [&](YAML::Node& tree) {
    for (std::size_t f = 0; f < fixed.size(); ++f) {
      try {
        apply(tree, fixed[f].first, YAML::Load(fixed[f].second));
      } catch (const std::runtime_error& e) {
        fail(ctx, fixed_nodes[f], "set", e.what());
      }
    }
  };

  // Metrics.
  if (root["metrics"]) {
    const YAML::Node m = root["metrics"];
    if (!m.IsSequence() || m.size() == 0)
      fail(ctx, m, "metrics", "expected a non-empty list of metric names");
    std::string allowed;
    for (const std::string& n : metric_names()) allowed += (allowed.empty() ? "" : ", ") + n;
    for (const auto& item : m) {
      const std::string name = item.IsScalar() ? item.Scalar() : "";
      if (std::find(metric_names().begin(), metric_names().end(), name) == metric_names().end())
        fail(ctx, item, "metrics", "unknown metric '" + name + "' (allowed: " + allowed + ")");
      plan.metrics.push_back(name);
    }
  } else {
    plan.metrics = metric_names();
  }

  // Base scenarios: one file, or one generated text per combination of the generate axes.
  std::map<std::vector<std::string>, std::string> generated_texts;
  auto generated_text = [&](const std::map<std::string, YAML::Node>& opts, const YAML::Node& at) {
    const std::vector<std::string> argv = generator_argv(options.make_scenario, opts);
    auto found = generated_texts.find(argv);
    if (found != generated_texts.end()) return found->second;
    const ProgramResult result = run_program(argv);
    if (result.status != 0) {
      std::string args;
      for (std::size_t i = 1; i + 2 < argv.size(); ++i) args += " " + argv[i];
      std::string why = result.err.empty() ? result.out : result.err;
      while (!why.empty() && why.back() == '\n') why.pop_back();
      const std::size_t last_line = why.rfind('\n');
      fail(ctx, at, "scenario.generate",
           "make-scenario" + args +
               " failed: " + (last_line == std::string::npos ? why : why.substr(last_line + 1)));
    }
    generated_texts[argv] = result.out;
    return result.out;
  };
  std::string file_text;
  if (!generated) file_text = read_text_file(base_file);
  const std::string base_label = generated ? std::string("scenario.generate") : base_file;

  auto load_or_fail = [&](const std::string& text, const YAML::Node& at, const std::string& what) {
    try {
      load_scenario_string(text, what, options.max_steps);
    } catch (const ScenarioError& e) {
      fail(ctx, at, e.field().empty() ? what : e.field(), e.problem() + " (in " + what + ")");
    }
  };
  auto apply_or_fail = [&](YAML::Node& tree, const RawAxis& r, const std::string& value) {
    try {
      apply(tree, r.path, YAML::Load(value));
    } catch (const std::runtime_error& e) {
      fail_at(ctx, r.axis.line, r.axis.column, r.axis.key, e.what());
    }
  };
  auto emit = [](const YAML::Node& tree) {
    YAML::Emitter out;
    out << tree;
    return std::string(out.c_str()) + "\n";
  };

  // The base itself, and each listed value applied alone, must load: a value the scenario
  // loader refuses is the sweep file's error, found here, not one failed point per value.
  {
    std::map<std::string, YAML::Node> opts = generate;
    for (const RawAxis& r : raw)
      if (r.path.generate && !r.axis.random())
        opts[r.path.segments[1].name] = YAML::Load(r.axis.values[0]);
    const std::string base_text = generated ? generated_text(opts, scenario) : file_text;
    load_or_fail(base_text, scenario, base_label);
    YAML::Node base_tree = YAML::Load(base_text);
    if (!fixed.empty()) {
      apply_fixed(base_tree);
      try {
        load_scenario_string(emit(base_tree), "point", options.max_steps);
      } catch (const ScenarioError& e) {
        fail(ctx, root["set"], "set",
             "the base scenario with these values does not load: " +
                 (e.field().empty() ? "" : e.field() + ": ") + e.problem());
      }
    }
    for (const RawAxis& r : raw) {
      if (r.axis.random()) continue;
      for (std::size_t v = 0; v < r.axis.values.size(); ++v) {
        if (r.path.generate) {
          std::map<std::string, YAML::Node> one = opts;
          one[r.path.segments[1].name] = YAML::Load(r.axis.values[v]);
          generated_text(one, r.value_nodes[v]);
          continue;
        }
        YAML::Node tree = YAML::Clone(base_tree);
        apply_or_fail(tree, r, r.axis.values[v]);
        try {
          load_scenario_string(emit(tree), "point", options.max_steps);
        } catch (const ScenarioError& e) {
          fail(ctx, r.value_nodes[v], r.axis.key,
               r.axis.key + " = " + r.axis.values[v] + " does not fit the base scenario: " +
                   (e.field().empty() ? "" : e.field() + ": ") + e.problem());
        }
      }
    }
  }

  // Points: grid = every combination, first axis slowest; random = every combination of the
  // list and range axes, times `samples` draws of all random axes together (innermost).
  std::vector<std::size_t> crossed, joint;
  for (std::size_t a = 0; a < raw.size(); ++a)
    (plan.mode == "random" && raw[a].axis.random() ? joint : crossed).push_back(a);
  std::int64_t total = 1;
  for (std::size_t a : crossed) total *= std::int64_t(raw[a].axis.values.size());
  if (plan.mode == "random") total *= plan.samples;
  if (total > 10'000'000) fail(ctx, axes, "axes", "more than 10 million points");
  std::map<std::string, YAML::Node> parsed_bases;
  for (std::int64_t index = 0; index < total; ++index) {
    Point point;
    point.index = index;
    point.value_index.assign(raw.size(), 0);
    std::int64_t rest = index;
    if (plan.mode == "random") {
      for (std::size_t a : joint) point.value_index[a] = std::size_t(rest % plan.samples);
      rest /= plan.samples;
    }
    for (auto a = crossed.rbegin(); a != crossed.rend(); ++a) {
      const auto n = std::int64_t(raw[*a].axis.values.size());
      point.value_index[*a] = std::size_t(rest % n);
      rest /= n;
    }
    std::map<std::string, YAML::Node> opts = generate;
    for (std::size_t a = 0; a < raw.size(); ++a)
      if (raw[a].path.generate)
        opts[raw[a].path.segments[1].name] = YAML::Load(plan.value(point, a));
    const std::string base_text = generated ? generated_text(opts, scenario) : file_text;
    std::string header = "# consensus-sweep: point " + std::to_string(index) + " of sweep '" +
                         plan.name + "' (" + fs::path(path).filename().string() + ")\n#";
    for (std::size_t a = 0; a < raw.size(); ++a)
      header += std::string(a ? "," : "") + " " + raw[a].axis.key + " = " + plan.value(point, a);
    header += "\n";
    bool changes_tree = false;
    for (const RawAxis& r : raw) changes_tree |= !r.path.generate;
    changes_tree |= !fixed.empty();
    if (!changes_tree) {
      point.scenario_text = header + base_text;  // generated text as make-scenario wrote it
    } else {
      auto parsed = parsed_bases.find(base_text);
      if (parsed == parsed_bases.end())
        parsed = parsed_bases.emplace(base_text, YAML::Load(base_text)).first;
      YAML::Node tree = YAML::Clone(parsed->second);
      apply_fixed(tree);
      for (std::size_t a = 0; a < raw.size(); ++a)
        if (!raw[a].path.generate) apply_or_fail(tree, raw[a], plan.value(point, a));
      point.scenario_text = header + emit(tree);
    }
    plan.points.push_back(std::move(point));
  }
  return plan;
}

}  // namespace consensus::sweep
