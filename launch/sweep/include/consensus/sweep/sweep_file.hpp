#pragma once
// A sweep file: a base scenario, axes over its keys and which metrics go into the table
// (docs/sweeps.md). Loaded and expanded into every point's scenario text before any point runs,
// so a bad file is refused as "file:line:column: field: problem" with nothing started.
#include <cstdint>
#include <string>
#include <vector>

#include "consensus/scenario/scenario.hpp"
#include "consensus/scenario/scenario_schema.hpp"

namespace consensus::sweep {

/// A sweep file that cannot be used; what() is "file:line:column: field: problem".
class SweepFileError : public scenario::ScenarioError {
 public:
  using scenario::ScenarioError::ScenarioError;
};

/// How an axis gives its values.
enum class Draw { List, Range, Uniform, Normal };
const char* draw_name(Draw draw);

struct Axis {
  std::string key;  ///< a scenario key path ("graph.delay", "robots[2].q0") or "generate.<option>"
  Draw draw = Draw::List;
  /// Each value as YAML flow text, exactly as it goes into the point's scenario ("0.02",
  /// "[0.1, -0.2]", "exact"). For a random draw: one value per sample.
  std::vector<std::string> values;
  bool random() const { return draw == Draw::Uniform || draw == Draw::Normal; }
  int line = 0, column = 0;  ///< where the axis is in the sweep file
};

struct Point {
  std::int64_t index = 0;
  std::vector<std::size_t> value_index;  ///< per axis, into Axis::values
  std::string scenario_text;             ///< the scenario this point runs, as written to its folder
};

struct SweepPlan {
  std::string file;  ///< the sweep file as given
  std::string text;  ///< its text as loaded
  std::string name;
  std::string description;
  std::string base;  ///< the base scenario's file, or "make-scenario ..." for generated graphs
  std::string mode;  ///< "grid" or "random"
  std::int64_t samples = 0;
  std::vector<Axis> axes;
  std::vector<std::string> metrics;  ///< table columns after the axes, in order
  bool ignore_check = false;         ///< run points the pre-flight check refuses
  std::int64_t max_steps = scenario::kDefaultMaxSteps;
  std::vector<Point> points;
  /// The value of `axis` at `point`, as text.
  const std::string& value(const Point& point, std::size_t axis) const {
    return axes[axis].values[point.value_index[axis]];
  }
};

/// Metric names a sweep file may list (and the default, all of them, in this order).
const std::vector<std::string>& metric_names();

struct LoadOptions {
  /// The generator of generated graphs (tools/make-scenario), needed only by sweep files that
  /// use `scenario: {generate: ...}`.
  std::string make_scenario;
  /// Where a bare scenario name ("paper-case2-T0.02") is looked up when it is not a file next
  /// to the sweep file: the shipped scenarios.
  std::vector<std::string> scenario_dirs;
  std::int64_t max_steps = scenario::kDefaultMaxSteps;
};

/// Loads, validates and expands a sweep file: every axis value is checked against the scenario
/// schema and, applied alone to the base, by the scenario loader. Throws SweepFileError.
SweepPlan load_sweep_file(const std::string& path, const LoadOptions& options);

/// The sweep file's schema (same form as the scenario's) and as Markdown for docs/sweeps.md.
const std::vector<scenario::SchemaField>& sweep_schema();
std::string sweep_schema_markdown();

}  // namespace consensus::sweep
