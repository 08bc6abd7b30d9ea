#include "consensus/scenario/scenario.hpp"

#include <sys/stat.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <sstream>

#include "consensus/method/graph.hpp"
#include "consensus/net/ipv4.hpp"
#include "consensus/plant/udp_link.hpp"
#include "consensus/scenario/scenario_schema.hpp"

using consensus::method::ControllerGains;
using consensus::method::ControlMode;
using consensus::method::ControlSettings;
using consensus::method::Digraph;
using consensus::method::InEdge;
using consensus::method::JitterDistribution;
using consensus::method::JitterSpec;
using consensus::method::LossModel;
using consensus::method::LossSpec;
using consensus::method::NetworkSpec;
using consensus::method::Property1Set;
using consensus::method::RetractionSettings;
using consensus::method::RobotSetup;
using consensus::method::SignFunction;
using consensus::method::UpdateLaw;
using consensus::method::VariationSpec;
using consensus::net::parse_ipv4;

namespace consensus::scenario {

ScenarioError::ScenarioError(std::string file, int line, int column, std::string field,
                             std::string problem)
    : error::Error(error::Kind::BadInput, std::move(problem),
                   {-1, "", {std::move(file), line, column, std::move(field)}}) {}

namespace {

std::string format_number(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.10g", value);
  return buffer;
}

/// The words of an option in the file, and the value each stands for.
template <class E>
struct Choice {
  const char* name;
  E value;
};
constexpr Choice<SignFunction> kSignChoices[] = {{"smooth", SignFunction::Smooth},
                                                 {"exact", SignFunction::Exact}};
constexpr Choice<UpdateLaw> kUpdateLawChoices[] = {{"s_bar", UpdateLaw::SlidingCorrected},
                                                   {"s_hat", UpdateLaw::ObservedSliding}};
constexpr Choice<ControlMode> kModeChoices[] = {{"continuous", ControlMode::Continuous},
                                                {"sampled", ControlMode::Sampled}};
constexpr Choice<JitterDistribution> kJitterChoices[] = {{"uniform", JitterDistribution::Uniform},
                                                         {"normal", JitterDistribution::Normal},
                                                         {"pareto", JitterDistribution::Pareto}};
constexpr Choice<LossModel> kLossChoices[] = {{"bernoulli", LossModel::Bernoulli},
                                              {"gilbert_elliott", LossModel::GilbertElliott}};
constexpr Choice<plant::PlantBackend> kBackendChoices[] = {
    {"analytic", plant::PlantBackend::Analytic},
    {"mujoco", plant::PlantBackend::Mujoco},
    {"link", plant::PlantBackend::Link}};

template <class E, std::size_t N>
std::string choice_name(const Choice<E> (&choices)[N], E value) {
  for (const Choice<E>& c : choices)
    if (c.value == value) return c.name;
  return "?";
}

/// "a | b" for the schema table, or "'a' or 'b'" for an error message.
template <class E, std::size_t N>
std::string choice_list(const Choice<E> (&choices)[N], bool quoted) {
  std::string text;
  for (std::size_t i = 0; i < N; ++i) {
    if (i) text += quoted ? (i + 1 == N ? " or " : ", ") : " | ";
    text += quoted ? "'" + std::string(choices[i].name) + "'" : std::string(choices[i].name);
  }
  return text;
}

}  // namespace

const std::vector<SchemaField>& scenario_schema() {
  const Scenario scenario;
  const ControllerGains gains;
  const RetractionSettings retraction;
  const EdgeSpec edge;
  const OutputSpec output;
  const ControlSettings control;
  const plant::HardwareSettings hardware;
  static const std::vector<SchemaField> table = {
      {"(top level)", "name", "string", "required", "Short name of the scenario; used in reports."},
      {"(top level)", "description", "string", "\"\"", "Free text."},
      {"(top level)", "time", "mapping", "required", "Step and horizon, see `time`."},
      {"(top level)", "gravity", "number >= 0", format_number(scenario.gravity),
       "Gravity [m/s^2] along -y of every base frame; 0 for arms in a horizontal plane (the "
       "paper). Non-zero adds n gravity parameters to a."},
      {"(top level)", "controller", "mapping", "required",
       "Gains shared by all robots, see `controller`."},
      {"(top level)", "retraction", "mapping", "enabled",
       "Parameter retraction (docs/method.md §5.2), see `retraction`."},
      {"(top level)", "robots", "list of mappings", "required", "The robots, see `robots[]`."},
      {"(top level)", "graph", "mapping", "required", "Communication graph, see `graph`."},
      {"(top level)", "output", "mapping", "see `output`", "What a run writes."},
      {"(top level)", "hosts", "list of mappings", "none",
       "Machines of a multi-host run, see `hosts[]`."},
      {"(top level)", "clock_host", "string", "first host", "Host that runs the clock master."},
      {"(top level)", "control", "mapping", "continuous",
       "Continuous reference or sampled-data control, see `control`."},
      {"(top level)", "security", "mapping", "off",
       "DDS Security for distributed runs, see `security` and docs/security.md."},
      {"(top level)", "hardware", "mapping", "see `hardware`",
       "How every robot is driven in sampled mode; robots[].hardware overrides it."},
      {"control", "mode", choice_list(kModeChoices, false), choice_name(kModeChoices, control.mode),
       "continuous: plant and controller in one RK4 step (the reference); sampled: the agent "
       "reads q_k every `time.step`, writes tau_k held over the period, and integrates its "
       "observer and estimates from what it measured (docs/method.md §7.1)."},
      {"control", "observer_substeps", "integer >= 1", std::to_string(control.observer_substeps),
       "Sampled: RK4 steps of observer and estimates per control period."},
      {"hardware", "backend", choice_list(kBackendChoices, false),
       choice_name(kBackendChoices, hardware.backend),
       "Sampled: analytic model or MuJoCo in the agent process, or a link to another process "
       "that owns the arm (docs/hardware.md)."},
      {"hardware", "address", "IPv4:port", "\"\"",
       "Link: a running driver's address; empty = consensus-launch starts consensus-robot."},
      {"hardware", "key_file", "path", "\"\"",
       "Link, with `address`: the link key file that driver was started with (64 hex digits, "
       "yours, mode 0600; docs/hardware.md)."},
      {"hardware", "physics", "analytic | mujoco", choice_name(kBackendChoices, hardware.physics),
       "Link: the physics consensus-robot runs."},
      {"hardware", "physics_step", "number > 0", format_number(hardware.physics_step),
       "Largest physics step [s]; each control period is split into whole steps."},
      {"hardware", "torque_limit", "number or list > 0", "none",
       "Link: consensus-robot clamps |tau_k| per joint to this."},
      {"hardware", "encoder_resolution", "number >= 0", format_number(hardware.encoder_resolution),
       "Link: quantisation step [rad] of the measured positions; 0 = none."},
      {"hardware", "encoder_noise", "number >= 0", format_number(hardware.encoder_noise),
       "Link: standard deviation [rad] of Gaussian noise on measured positions; 0 = none."},
      {"hardware", "noise_seed", "integer >= 0", std::to_string(hardware.noise_seed),
       "Link: seed of the encoder noise (same seed, same noise)."},
      {"hardware", "watchdog_periods", "integer >= 1", std::to_string(hardware.watchdog_periods),
       "Link: consensus-robot stops the arm (zero torque, fault) after this many periods "
       "without a command when it runs on its own clock."},
      {"hardware", "link_timeout", "number > 0", format_number(hardware.link_timeout),
       "Link: wall time [s] after which the agent takes a silent robot for dead."},
      {"time", "step", "number > 0", "required",
       "Fixed RK4 step h [s]; 1 ms for the paper scenarios; keep h below the stiffness limit "
       "(`consensus-check`, docs/method.md §6.4)."},
      {"time", "horizon", "number > 0", "required",
       "Simulated duration [s]; a whole number of steps, at most 1e8 of them."},
      {"controller", "alpha", "number > 0", "required",
       "Consensus gain of the reference velocity (31)."},
      {"controller", "K", "number or list > 0", "required",
       "Diagonal of K_i (one value for all joints, or one per joint)."},
      {"controller", "Gamma", "number or list >= 0", "required",
       "Diagonal of the update gain Gamma_di (one value, or one per parameter)."},
      {"controller", "lambda1", "number > 0", "required", "Observer gain Lambda1 = lambda1 I."},
      {"controller", "lambda2", "number > 0", "required", "Observer gain Lambda2 = lambda2 I."},
      {"controller", "sign", choice_list(kSignChoices, false),
       choice_name(kSignChoices, gains.sign),
       "Sign function of the sliding observer: tanh(a y/2) or the discontinuous sign."},
      {"controller", "sign_slope", "number > 0", format_number(gains.sign_slope),
       "Slope a of the smooth sign."},
      {"controller", "update_law", choice_list(kUpdateLawChoices, false),
       choice_name(kUpdateLawChoices, gains.update_law),
       "Sliding variable in the update law (15)."},
      {"controller", "eigen_floor", "number > 0", format_number(gains.eigen_floor),
       "Eigenvalue floor epsilon_H on the estimated inertia (docs/method.md §5.1)."},
      {"retraction", "enabled", "bool", retraction.enabled ? "true" : "false",
       "Retract the estimate onto the Property-1 set after every step."},
      {"retraction", "center", "list", "required if enabled",
       "Fixed interior point a_c of the feasible set (length = number of parameters)."},
      {"retraction", "lambda_lo", "number > 0", format_number(retraction.lambda_lo),
       "Lower eigenvalue bound of the feasible set."},
      {"retraction", "lambda_hi", "number > lambda_lo", format_number(retraction.lambda_hi),
       "Upper eigenvalue bound of the feasible set."},
      {"retraction", "bisection_iterations", "integer >= 1",
       std::to_string(retraction.bisection_iterations),
       "Bisection iterations for the retraction factor."},
      {"robots[]", "id", "integer 1..2147483647", "required",
       "Robot id, unique; names the CSV file robot_<id>.csv."},
      {"robots[]", "host", "string", "\"\"",
       "Host (from `hosts`) that runs this robot in a multi-host run."},
      {"robots[]", "links", "list of mappings", "required",
       "Links from base to tip, see `links[]`; their count is the number of joints n."},
      {"robots[]", "q0", "list (n)", "required", "Initial joint positions [rad]."},
      {"robots[]", "v0", "list (n)", "zeros",
       "Initial joint velocities [rad/s] (not measured by the agent)."},
      {"robots[]", "xhat0", "list (n)", "q0", "Initial observer position; (C1) asks for q0."},
      {"robots[]", "vhat0", "list (n)", "zeros", "Initial observed velocity."},
      {"robots[]", "ahat0", "list", "required",
       "Initial parameter estimate (n(n+1)/2 values, + n with gravity)."},
      {"robots[]", "hardware", "mapping", "none",
       "Per-robot overrides of `hardware` keys (`address` and `key_file` only here)."},
      {"robots[]", "controller", "mapping", "none",
       "Per-robot overrides of `controller` keys (not alpha)."},
      {"links[]", "mass", "number > 0", "required", "Link mass [kg]."},
      {"links[]", "length", "number > 0", "required", "Joint-to-joint length [m]."},
      {"links[]", "com", "number >= 0", "length/2",
       "Distance from the joint to the centre of mass [m]."},
      {"links[]", "inertia", "number >= 0", "mass length^2/12",
       "Inertia about the centre of mass [kg m^2]."},
      {"graph", "weight", "number > 0", format_number(edge.weight),
       "Default weight w_ij of an edge."},
      {"graph", "delay", "number >= 0", format_number(edge.delay),
       "Default delay T_ij [s] of an edge; a whole number of steps."},
      {"graph", "edges", "list", "required",
       "Edges, each `\"j -> i\"` (i receives from j) or a mapping, see `edges[]`."},
      {"graph", "network", "mapping", "none",
       "Network model of every edge (jitter, variation, loss) or a replayed run, see `network` "
       "and docs/networks.md."},
      {"graph", "network_seed", "integer >= 0", std::to_string(scenario.network_seed),
       "Seed of the network models: each edge draws from its own stream of (seed, from, to)."},
      {"edges[]", "from", "robot id", "required", "Sender j."},
      {"edges[]", "to", "robot id", "required", "Receiver i."},
      {"edges[]", "weight", "number > 0", "graph.weight", "w_ij."},
      {"edges[]", "delay", "number >= 0", "graph.delay", "T_ij [s], a whole number of steps."},
      {"edges[]", "network", "mapping", "graph.network",
       "This edge's network model; each of jitter, variation, loss given here replaces "
       "graph.network's."},
      {"network", "jitter", "mapping", "none",
       "Extra delay per sample on top of `delay`, in [0, max], rounded up to whole steps; see "
       "`network.jitter`."},
      {"network", "variation", "mapping", "none",
       "Deterministic time-varying extra delay: `periodic` or `trace`; see `network.variation`."},
      {"network", "loss", "mapping", "none", "Lost samples; see `network.loss`."},
      {"network", "trace", "run folder", "none",
       "graph.network only, alone: replay the network of that run's network.csv (which sample "
       "each robot used at each step)."},
      {"network.jitter", "distribution", choice_list(kJitterChoices, false), "required",
       "tc-netem's distributions, truncated to [0, max]."},
      {"network.jitter", "max", "number >= 0", "required", "Largest extra delay [s]."},
      {"network.jitter", "mean", "number in [0, max]", "max/2",
       "normal, pareto: netem's delay mu [s] (not for uniform)."},
      {"network.jitter", "sd", "number >= 0", "max/6",
       "normal, pareto: netem's jitter sigma [s] (not for uniform)."},
      {"network.variation", "periodic", "mapping", "none",
       "amplitude A [s] and period P [s]: extra delay A (1 - cos(2 pi t / P)) / 2."},
      {"network.variation", "trace", "CSV file", "none",
       "Per sample extra delay [s] (`step,delay` rows for steps 0..K, `lost` for a lost sample); "
       "relative to the scenario file."},
      {"network.variation.periodic", "amplitude", "number >= 0", "required", "[s]"},
      {"network.variation.periodic", "period", "number > 0", "required", "[s]"},
      {"network.loss", "model", choice_list(kLossChoices, false), "required",
       "tc-netem's loss models: independent, or the Gilbert-Elliott chain (netem gemodel)."},
      {"network.loss", "p", "probability", "required",
       "bernoulli: loss probability; gilbert_elliott: good -> bad transition probability."},
      {"network.loss", "r", "probability", "1 - p", "gilbert_elliott: bad -> good."},
      {"network.loss", "h", "probability", "0", "gilbert_elliott: 1 - h is the loss in bad."},
      {"network.loss", "k", "probability", "1", "gilbert_elliott: 1 - k is the loss in good."},
      {"output", "every", "integer >= 1", std::to_string(output.every),
       "Write a CSV row every this many steps (the last step is always written)."},
      {"output", "checkpoints", "list", "[]",
       "Times [s] at which the summary reports the spread; each on a written row."},
      {"output", "convergence_tolerance", "number > 0", format_number(output.convergence_tolerance),
       "Spread [rad] below which the run counts as converged."},
      {"output", "mcap", "boolean", output.mcap ? "true" : "false",
       "Also write run.mcap, the run for Foxglove, Lichtblick and PlotJuggler "
       "(docs/recording.md)."},
      {"output", "network_trace", "bool", output.network_trace ? "true" : "false",
       "Write network.csv: per step and edge the sample used, its age in steps, and whether the "
       "sample due then was lost (docs/networks.md)."},
      {"security", "enabled", "boolean", "false",
       "Authenticated, encrypted run whose permissions follow the graph (as "
       "consensus-launch --secure); never falls back to a plain run."},
      {"security", "dir", "path", "\"\" (a new CA per run)",
       "Security folder made by `consensus-security init` (one CA per lab, multi-host runs)."},
      {"hosts[]", "name", "string", "required", "Host name, used by robots[].host and --host."},
      {"hosts[]", "address", "IPv4 address", "required",
       "Unicast address of that host for DDS discovery; each host has its own."},
      {"hosts[]", "ssh", "string", "\"\" (started by hand)",
       "OpenSSH destination (`user@host` or a ssh_config alias) through which consensus-launch "
       "starts this host's part; see docs/architecture.md, \"Several machines\"."},
      {"hosts[]", "prefix", "absolute path", "\"\" (the launcher's own)",
       "Where consensus is installed on that host (its `bin/consensus-launch` is run)."},
  };
  return table;
}

std::string schema_markdown(const std::vector<SchemaField>& table) {
  std::ostringstream md;
  std::string section;
  for (const SchemaField& f : table) {
    if (section != f.section) {
      section = f.section;
      md << "\n### `" << section << "`\n\n| key | type | default | meaning |\n|---|---|---|---|\n";
    }
    md << "| `" << f.key << "` | " << f.type << " | " << f.default_value << " | " << f.description
       << " |\n";
  }
  return md.str();
}

std::string scenario_schema_markdown() { return schema_markdown(scenario_schema()); }

namespace {

struct Context {
  std::string file;
  std::int64_t max_steps = kDefaultMaxSteps;
};

[[noreturn]] void fail(const Context& ctx, const YAML::Node& node, const std::string& field,
                       const std::string& problem) {
  const YAML::Mark mark = node.IsDefined() ? node.Mark() : YAML::Mark::null_mark();
  const int line = mark.line >= 0 ? mark.line + 1 : 0;
  const int column = mark.column >= 0 ? mark.column + 1 : 0;
  throw ScenarioError(ctx.file, line, column, field, problem);
}

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

/// A YAML mapping read against one section of the schema table.
class Fields {
 public:
  Fields(const Context& ctx, const YAML::Node& node, std::string path, const char* section)
      : ctx_(ctx), node_(node), path_(std::move(path)) {
    if (!node.IsMap()) fail(ctx, node, path_, "expected a mapping");
    std::set<std::string> known;
    for (const SchemaField& f : scenario_schema())
      if (std::string(f.section) == section) known.insert(f.key);
    for (const auto& entry : node) {
      // A key that is itself a list or mapping ("? [a]: b") has no name: refuse it by position.
      if (!entry.first.IsScalar()) fail(ctx, entry.first, path_, "a key must be a plain name");
      const std::string key = entry.first.as<std::string>();
      if (!known.count(key)) {
        std::string allowed;
        for (const auto& k : known) allowed += (allowed.empty() ? "" : ", ") + k;
        fail(ctx, entry.first, join(path_, key), "unknown key (allowed: " + allowed + ")");
      }
    }
  }

  const Context& ctx() const { return ctx_; }
  const std::string& path() const { return path_; }
  const YAML::Node& node() const { return node_; }
  bool has(const char* key) const { return bool(node_[key]); }
  YAML::Node operator[](const char* key) const { return node_[key]; }
  std::string field(const char* key) const { return join(path_, key); }

  YAML::Node required(const char* key) const {
    YAML::Node value = node_[key];
    if (!value) fail(ctx_, node_, field(key), "missing (required)");
    return value;
  }

  double number(const char* key) const { return to_number(required(key), field(key)); }
  double number(const char* key, double fallback) const {
    return has(key) ? to_number(node_[key], field(key)) : fallback;
  }
  std::int64_t integer(const char* key, std::int64_t fallback) const {
    if (!has(key)) return fallback;
    return to_integer(node_[key], field(key));
  }
  std::string text(const char* key, const std::string& fallback) const {
    if (!has(key)) return fallback;
    return to_text(node_[key], field(key));
  }
  bool flag(const char* key, bool fallback) const {
    if (!has(key)) return fallback;
    const YAML::Node value = node_[key];
    bool result = false;
    if (!value.IsScalar() || !YAML::convert<bool>::decode(value, result))
      fail(ctx_, value, field(key), "expected true or false");
    return result;
  }

  double to_number(const YAML::Node& value, const std::string& name) const {
    if (!value.IsScalar()) fail(ctx_, value, name, "expected a number");
    double result = 0.0;
    if (!YAML::convert<double>::decode(value, result))
      fail(ctx_, value, name, "expected a number, got '" + value.Scalar() + "'");
    if (!std::isfinite(result)) fail(ctx_, value, name, "must be finite, got " + value.Scalar());
    return result;
  }
  std::int64_t to_integer(const YAML::Node& value, const std::string& name) const {
    long long result = 0;
    if (!value.IsScalar() || !YAML::convert<long long>::decode(value, result))
      fail(ctx_, value, name, "expected an integer");
    return result;
  }
  /// Robot ids, counts and iterations: they travel as int32 on the wire (idl/consensus.idl)
  /// and are int in the code, so a larger value would wrap (4294967302 -> 6).
  int to_int32(const YAML::Node& value, const std::string& name) const {
    const std::int64_t result = to_integer(value, name);
    if (result < std::numeric_limits<std::int32_t>::min() ||
        result > std::numeric_limits<std::int32_t>::max())
      fail(ctx_, value, name,
           "must fit in 32 bits (at most " +
               std::to_string(std::numeric_limits<std::int32_t>::max()) + "), got " +
               std::to_string(result));
    return int(result);
  }
  int int32(const char* key, int fallback) const {
    if (!has(key)) return fallback;
    return to_int32(node_[key], field(key));
  }
  std::string to_text(const YAML::Node& value, const std::string& name) const {
    if (!value.IsScalar()) fail(ctx_, value, name, "expected a string");
    return value.Scalar();
  }
  Eigen::VectorXd vector(const YAML::Node& value, const std::string& name) const {
    if (!value.IsSequence()) fail(ctx_, value, name, "expected a list of numbers");
    Eigen::VectorXd result(value.size());
    for (std::size_t i = 0; i < value.size(); ++i)
      result[Eigen::Index(i)] = to_number(value[i], name + "[" + std::to_string(i) + "]");
    return result;
  }
  /// A list of exactly `size` numbers, or a scalar broadcast to that size.
  Eigen::VectorXd diagonal(const YAML::Node& value, const std::string& name, int size,
                           const char* what) const {
    if (value.IsScalar()) return Eigen::VectorXd::Constant(size, to_number(value, name));
    Eigen::VectorXd result = vector(value, name);
    if (result.size() != size)
      fail(ctx_, value, name,
           "has " + std::to_string(result.size()) + " values, expected " + std::to_string(size) +
               " (" + what + ") or a single number");
    return result;
  }

  void positive(const char* key, double value) const {
    if (!(value > 0.0))
      fail(ctx_, node_[key], field(key), "must be positive, got " + format_number(value));
  }
  void non_negative(const char* key, double value) const {
    if (value < 0.0)
      fail(ctx_, node_[key], field(key), "must not be negative, got " + format_number(value));
  }

 private:
  const Context& ctx_;
  YAML::Node node_;
  std::string path_;
};

template <class E, std::size_t N>
E parse_choice(const Fields& f, const char* key, const Choice<E> (&choices)[N], E fallback) {
  if (!f.has(key)) return fallback;
  const std::string text = f.text(key, "");
  for (const Choice<E>& c : choices)
    if (text == c.name) return c.value;
  fail(f.ctx(), f[key], f.field(key),
       "must be " + choice_list(choices, true) + ", got '" + text + "'");
}

/// Shared controller settings; K and Gamma stay as YAML until each robot's size is known.
struct ControllerDefaults {
  ControllerGains gains;
  YAML::Node K, Gamma;
  std::string K_field, Gamma_field;
};

void parse_scalar_gains(const Fields& f, ControllerGains& g, bool top_level) {
  if (top_level) {
    g.alpha = f.number("alpha");
    f.positive("alpha", g.alpha);
    g.lambda1 = f.number("lambda1");
    g.lambda2 = f.number("lambda2");
  } else {
    g.lambda1 = f.number("lambda1", g.lambda1);
    g.lambda2 = f.number("lambda2", g.lambda2);
  }
  if (f.has("lambda1") || top_level) f.positive("lambda1", g.lambda1);
  if (f.has("lambda2") || top_level) f.positive("lambda2", g.lambda2);
  g.sign = parse_choice(f, "sign", kSignChoices, g.sign);
  g.sign_slope = f.number("sign_slope", g.sign_slope);
  if (f.has("sign_slope")) f.positive("sign_slope", g.sign_slope);
  g.update_law = parse_choice(f, "update_law", kUpdateLawChoices, g.update_law);
  g.eigen_floor = f.number("eigen_floor", g.eigen_floor);
  if (f.has("eigen_floor")) f.positive("eigen_floor", g.eigen_floor);
}

std::int64_t whole_steps(const Fields& f, const char* key, double seconds, double step,
                         const YAML::Node& where, const std::string& field) {
  const double ratio = seconds / step;
  const std::int64_t limit = f.ctx().max_steps;
  if (ratio > double(limit))
    fail(f.ctx(), where, field,
         format_number(seconds) + " s is " + format_number(ratio) + " steps of " +
             format_number(step) + " s; at most " + std::to_string(limit) +
             " steps are allowed (each 1e8 steps: hours of computation and tens of GB of CSV "
             "per robot); --max-steps N raises the limit");
  const double rounded = std::round(ratio);
  if (std::abs(ratio - rounded) > 1e-9 * std::max(1.0, ratio))
    fail(f.ctx(), where, field,
         "must be a whole number of steps: " + format_number(seconds) + " s is " +
             format_number(ratio) + " steps of " + format_number(step) + " s");
  (void)key;
  return std::int64_t(rounded);
}

void probability(const Fields& f, const char* key, double value) {
  if (!(value >= 0.0 && value <= 1.0))
    fail(f.ctx(), f[key], f.field(key),
         "must be a probability in [0, 1], got " + format_number(value));
}

JitterSpec parse_jitter(const Fields& f) {
  JitterSpec j;
  j.distribution = parse_choice(f, "distribution", kJitterChoices, JitterDistribution::None);
  if (j.distribution == JitterDistribution::None)
    fail(f.ctx(), f.node(), f.field("distribution"),
         "missing (required: " + choice_list(kJitterChoices, true) + ")");
  j.max = f.number("max");
  f.non_negative("max", j.max);
  if (j.distribution == JitterDistribution::Uniform) {
    for (const char* key : {"mean", "sd"})
      if (f.has(key))
        fail(f.ctx(), f[key], f.field(key),
             "a uniform jitter is given by max alone (mean and sd are for normal and pareto)");
    return j;
  }
  j.mean = f.number("mean", j.max / 2);
  if (j.mean < 0.0 || j.mean > j.max)
    fail(f.ctx(), f["mean"], f.field("mean"),
         "must be in [0, max = " + format_number(j.max) + "], got " + format_number(j.mean));
  j.sd = f.number("sd", j.max / 6);
  f.non_negative("sd", j.sd);
  return j;
}

/// A per-sample delay trace: `step,delay` rows (an optional header), steps 0, 1, ..., at least
/// `samples` of them; `lost` for a lost sample (stored as -1).
std::shared_ptr<const std::vector<double>> load_delay_trace(const Fields& f, const char* key,
                                                            const std::string& path,
                                                            std::int64_t samples) {
  const auto where = [&](const std::string& problem) {
    fail(f.ctx(), f[key], f.field(key), problem);
  };
  std::ifstream in(path);
  if (!in) where("cannot open '" + path + "'");
  auto trace = std::make_shared<std::vector<double>>();
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    if (line_number == 1 && line.rfind("step", 0) == 0) continue;  // the header
    const auto comma = line.find(',');
    const std::string at = path + " line " + std::to_string(line_number) + ": ";
    if (comma == std::string::npos) where(at + "expected 'step,delay', got '" + line + "'");
    long long step = -1;
    char extra = 0;
    if (std::sscanf(line.substr(0, comma).c_str(), "%lld %c", &step, &extra) != 1)
      where(at + "the step is not an integer: '" + line.substr(0, comma) + "'");
    if (step != std::int64_t(trace->size()))
      where(at + "expected step " + std::to_string(trace->size()) + ", got " +
            std::to_string(step));
    const std::string value = line.substr(comma + 1);
    double delay = 0.0;
    if (value == "lost") {
      delay = -1.0;
    } else if (std::sscanf(value.c_str(), "%lf %c", &delay, &extra) != 1 || !std::isfinite(delay)) {
      where(at + "the delay is not a number of seconds or 'lost': '" + value + "'");
    } else if (delay < 0.0) {
      where(at + "a negative delay (" + value + " s)");
    }
    trace->push_back(delay);
  }
  if (std::int64_t(trace->size()) < samples)
    where("'" + path + "' is short: it has " + std::to_string(trace->size()) +
          " samples, the run sends " + std::to_string(samples) + " (steps 0.." +
          std::to_string(samples - 1) + ")");
  return trace;
}

/// The folder of the scenario file (relative paths inside it start there).
std::string scenario_folder(const Context& ctx) {
  const auto slash = ctx.file.rfind('/');
  if (ctx.file.empty() || ctx.file[0] == '<' || slash == std::string::npos) return "";
  return ctx.file.substr(0, slash + 1);
}

/// One `network` mapping over `spec` (graph.network's defaults, or an edge's overrides).
void parse_network(const Fields& f, NetworkSpec& spec, const Scenario& s, bool graph_level) {
  const Context& ctx = f.ctx();
  if (f.has("trace") && !graph_level)
    fail(ctx, f["trace"], f.field("trace"),
         "a replayed run is the whole graph's network: set it in graph.network");
  if (f.has("jitter"))
    spec.jitter = parse_jitter(Fields(ctx, f["jitter"], f.field("jitter"), "network.jitter"));
  if (f.has("variation")) {
    Fields v(ctx, f["variation"], f.field("variation"), "network.variation");
    if (v.has("periodic") == v.has("trace"))
      fail(ctx, v.node(), v.path(), "give exactly one of periodic and trace");
    spec.variation = VariationSpec{};
    if (v.has("periodic")) {
      Fields p(ctx, v["periodic"], v.field("periodic"), "network.variation.periodic");
      spec.variation.amplitude = p.number("amplitude");
      p.non_negative("amplitude", spec.variation.amplitude);
      spec.variation.period = p.number("period");
      p.positive("period", spec.variation.period);
    } else {
      std::string path = v.text("trace", "");
      if (path.empty()) fail(ctx, v["trace"], v.field("trace"), "must name a CSV file");
      if (path[0] != '/') path = scenario_folder(ctx) + path;
      spec.variation.trace = load_delay_trace(v, "trace", path, s.steps + 1);
    }
  }
  if (f.has("loss")) {
    Fields l(ctx, f["loss"], f.field("loss"), "network.loss");
    LossSpec loss;
    loss.model = parse_choice(l, "model", kLossChoices, LossModel::None);
    if (loss.model == LossModel::None)
      fail(ctx, l.node(), l.field("model"),
           "missing (required: " + choice_list(kLossChoices, true) + ")");
    loss.p = l.number("p");
    probability(l, "p", loss.p);
    if (loss.model == LossModel::Bernoulli) {
      for (const char* key : {"r", "h", "k"})
        if (l.has(key))
          fail(ctx, l[key], l.field(key),
               "bernoulli loss has p only (r, h, k are gilbert_elliott's)");
    } else {
      loss.r = l.number("r", 1.0 - loss.p);
      probability(l, "r", loss.r);
      loss.h = l.number("h", 0.0);
      probability(l, "h", loss.h);
      loss.k = l.number("k", 1.0);
      probability(l, "k", loss.k);
      if (loss.r == 0.0 && loss.p > 0.0 && loss.h < 1.0)
        fail(ctx, l.has("r") ? l["r"] : l.node(), l.field("r"),
             "r = 0: the chain never leaves the bad state, so from the first bad sample on the "
             "edge loses " +
                 format_number(100 * (1 - loss.h)) + " % of its samples forever");
    }
    spec.loss = loss;
  }
}

EdgeSpec parse_edge(const Context& ctx, const YAML::Node& node, const std::string& name,
                    double default_weight, double default_delay, const NetworkSpec& network,
                    const Scenario& s) {
  EdgeSpec edge;
  edge.weight = default_weight;
  edge.delay = default_delay;
  edge.network = network;
  if (node.IsScalar()) {
    // Compact form "j -> i": robot i receives from robot j.
    const std::string text = node.Scalar();
    const auto arrow = text.find("->");
    long long from = 0, to = 0;
    char extra = 0;
    if (arrow == std::string::npos ||
        std::sscanf(text.substr(0, arrow).c_str(), "%lld %c", &from, &extra) != 1 ||
        std::sscanf(text.substr(arrow + 2).c_str(), "%lld %c", &to, &extra) != 1)
      fail(ctx, node, name, "expected \"j -> i\" (robot ids) or a mapping, got '" + text + "'");
    for (const long long id : {from, to})
      if (id < 1 || id > std::numeric_limits<std::int32_t>::max())
        fail(ctx, node, name,
             "robot id " + std::to_string(id) + " is not in 1.." +
                 std::to_string(std::numeric_limits<std::int32_t>::max()));
    edge.from = int(from);
    edge.to = int(to);
    return edge;
  }
  Fields f(ctx, node, name, "edges[]");
  edge.from = f.to_int32(f.required("from"), f.field("from"));
  edge.to = f.to_int32(f.required("to"), f.field("to"));
  edge.weight = f.number("weight", default_weight);
  f.positive("weight", edge.weight);
  edge.delay = f.number("delay", default_delay);
  f.non_negative("delay", edge.delay);
  if (f.has("network")) {
    if (!s.network_replay.empty())
      fail(ctx, f["network"], f.field("network"),
           "graph.network replays a run: an edge cannot have its own model then");
    parse_network(Fields(ctx, f["network"], f.field("network"), "network"), edge.network, s, false);
  }
  return edge;
}

void parse_time(const Fields& top, Scenario& s) {
  Fields time(top.ctx(), top.required("time"), "time", "time");
  s.step = time.number("step");
  time.positive("step", s.step);
  const double horizon = time.number("horizon");
  time.positive("horizon", horizon);
  s.steps = whole_steps(time, "horizon", horizon, s.step, time["horizon"], "time.horizon");
}

ControllerDefaults parse_controller(const Fields& top) {
  ControllerDefaults defaults;
  Fields c(top.ctx(), top.required("controller"), "controller", "controller");
  parse_scalar_gains(c, defaults.gains, true);
  defaults.K = c.required("K");
  defaults.Gamma = c.required("Gamma");
  defaults.K_field = "controller.K";
  defaults.Gamma_field = "controller.Gamma";
  return defaults;
}

std::vector<plant::LinkParameters> parse_links(const Fields& f) {
  const Context& ctx = f.ctx();
  const YAML::Node links = f.required("links");
  if (!links.IsSequence() || links.size() == 0)
    fail(ctx, links, f.field("links"), "expected a non-empty list of links");
  std::vector<plant::LinkParameters> result;
  for (std::size_t l = 0; l < links.size(); ++l) {
    Fields lf(ctx, links[l], f.field("links") + "[" + std::to_string(l) + "]", "links[]");
    const double mass = lf.number("mass");
    lf.positive("mass", mass);
    const double length = lf.number("length");
    lf.positive("length", length);
    plant::LinkParameters link = plant::LinkParameters::uniform_rod(mass, length);
    link.com = lf.number("com", link.com);
    lf.non_negative("com", link.com);
    link.inertia = lf.number("inertia", link.inertia);
    lf.non_negative("inertia", link.inertia);
    result.push_back(link);
  }
  return result;
}

/// One robot's gains: the shared controller with this robot's overrides; K and Gamma sized now.
ControllerGains parse_robot_gains(const Fields& f, const ControllerDefaults& defaults, int n,
                                  int p) {
  const Context& ctx = f.ctx();
  ControllerGains gains = defaults.gains;
  YAML::Node K = defaults.K, Gamma = defaults.Gamma;
  std::string K_field = defaults.K_field, Gamma_field = defaults.Gamma_field;
  if (f.has("controller")) {
    Fields c(ctx, f["controller"], f.field("controller"), "controller");
    if (c.has("alpha"))
      fail(ctx, c["alpha"], c.field("alpha"),
           "alpha is common to all robots; set it in the top-level controller");
    parse_scalar_gains(c, gains, false);
    if (c.has("K")) K = c["K"], K_field = c.field("K");
    if (c.has("Gamma")) Gamma = c["Gamma"], Gamma_field = c.field("Gamma");
  }
  gains.K = f.diagonal(K, K_field, n, "one per joint");
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(gains.K[i] > 0.0))
      fail(ctx, K, K_field, "must be positive, got " + format_number(gains.K[i]));
  gains.Gamma = f.diagonal(Gamma, Gamma_field, p, "one per parameter");
  for (Eigen::Index i = 0; i < p; ++i)
    if (gains.Gamma[i] < 0.0)
      fail(ctx, Gamma, Gamma_field, "must not be negative, got " + format_number(gains.Gamma[i]));
  return gains;
}

void parse_control(const Fields& top, Scenario& s) {
  if (!top.has("control")) return;
  Fields c(top.ctx(), top["control"], "control", "control");
  s.control.mode = parse_choice(c, "mode", kModeChoices, s.control.mode);
  s.control.observer_substeps = c.int32("observer_substeps", s.control.observer_substeps);
  if (s.control.observer_substeps < 1)
    fail(c.ctx(), c["observer_substeps"], c.field("observer_substeps"), "must be >= 1");
}

/// `hardware` keys of one mapping over `hw` (the top-level defaults or a robot's overrides).
void parse_hardware(const Fields& f, plant::HardwareSettings& hw, int dof, bool robot_level) {
  const Context& ctx = f.ctx();
  hw.backend = parse_choice(f, "backend", kBackendChoices, hw.backend);
  if (f.has("address")) {
    if (!robot_level)
      fail(ctx, f["address"], f.field("address"), "an address belongs to one robot's hardware");
    hw.address = f.text("address", "");
    if (!plant::UdpAddress::parse_endpoint(hw.address))
      fail(ctx, f["address"], f.field("address"),
           "expected IPv4:port (for example 127.0.0.1:7001), got '" + hw.address + "'");
  }
  if (f.has("key_file")) {
    if (!robot_level)
      fail(ctx, f["key_file"], f.field("key_file"), "a link key belongs to one robot's hardware");
    hw.key_file = f.text("key_file", "");
    if (hw.key_file.empty())
      fail(ctx, f["key_file"], f.field("key_file"), "expected the path of a link key file");
  }
  hw.physics = parse_choice(f, "physics", kBackendChoices, hw.physics);
  if (hw.physics == plant::PlantBackend::Link)
    fail(ctx, f["physics"], f.field("physics"), "must be 'analytic' or 'mujoco'");
  hw.physics_step = f.number("physics_step", hw.physics_step);
  f.positive("physics_step", hw.physics_step);
  if (f.has("torque_limit") && dof > 0) {
    hw.torque_limit = f.diagonal(f["torque_limit"], f.field("torque_limit"), dof, "one per joint");
    for (Eigen::Index i = 0; i < dof; ++i)
      if (!(hw.torque_limit[i] > 0.0))
        fail(ctx, f["torque_limit"], f.field("torque_limit"),
             "must be positive, got " + format_number(hw.torque_limit[i]));
  }
  hw.encoder_resolution = f.number("encoder_resolution", hw.encoder_resolution);
  f.non_negative("encoder_resolution", hw.encoder_resolution);
  hw.encoder_noise = f.number("encoder_noise", hw.encoder_noise);
  f.non_negative("encoder_noise", hw.encoder_noise);
  const std::int64_t seed = f.integer("noise_seed", std::int64_t(hw.noise_seed));
  if (seed < 0) fail(ctx, f["noise_seed"], f.field("noise_seed"), "must be >= 0");
  hw.noise_seed = std::uint64_t(seed);
  hw.watchdog_periods = f.int32("watchdog_periods", hw.watchdog_periods);
  if (hw.watchdog_periods < 1)
    fail(ctx, f["watchdog_periods"], f.field("watchdog_periods"), "must be >= 1");
  hw.link_timeout = f.number("link_timeout", hw.link_timeout);
  f.positive("link_timeout", hw.link_timeout);
}

/// Cross-checks of one robot's effective hardware against the control mode.
void check_hardware(const Fields& f, const RobotSpec& robot, const Scenario& s) {
  const plant::HardwareSettings& hw = robot.hardware;
  const YAML::Node where = f.has("hardware") ? f["hardware"] : f.node();
  const std::string field = f.field("hardware");
  if (s.control.mode == ControlMode::Continuous && hw.backend != plant::PlantBackend::Analytic)
    fail(f.ctx(), where, field + ".backend",
         std::string("backend '") + plant::backend_name(hw.backend) +
             "' drives a robot by samples: it needs control.mode: sampled");
  if (hw.backend != plant::PlantBackend::Link &&
      (hw.torque_limit.size() > 0 || hw.encoder_resolution > 0.0 || hw.encoder_noise > 0.0 ||
       !hw.address.empty()))
    fail(f.ctx(), where, field,
         "torque_limit, encoder_*, and address are the robot side's (consensus-robot): they "
         "need backend: link");
  if (!hw.address.empty() && hw.key_file.empty())
    fail(f.ctx(), where, field + ".key_file",
         "a driver at address " + hw.address +
             " needs the link key file it was started with (hardware.key_file; "
             "docs/hardware.md, \"Threat model and keys\")");
  if (hw.address.empty() && !hw.key_file.empty())
    fail(f.ctx(), where, field + ".key_file",
         "a key file is for a driver at an address (hardware.address); consensus-launch gives "
         "its own consensus-robot a fresh key per run");
}

/// The robots, in file order; returns each robot's fields for later cross-checks.
std::vector<Fields> parse_robots(const Fields& top, const ControllerDefaults& defaults,
                                 const YAML::Node& hardware_defaults, Scenario& s) {
  const Context& ctx = top.ctx();
  const YAML::Node robots = top.required("robots");
  if (!robots.IsSequence() || robots.size() == 0)
    fail(ctx, robots, "robots", "expected a non-empty list of robots");
  std::map<int, std::string> seen_ids;
  std::vector<Fields> robot_fields;
  for (std::size_t r = 0; r < robots.size(); ++r) {
    const std::string name = "robots[" + std::to_string(r) + "]";
    Fields f(ctx, robots[r], name, "robots[]");
    RobotSpec robot;
    robot.id = f.to_int32(f.required("id"), f.field("id"));
    if (robot.id < 1) fail(ctx, f["id"], f.field("id"), "must be >= 1");
    if (seen_ids.count(robot.id))
      fail(ctx, f["id"], f.field("id"),
           "duplicate robot id " + std::to_string(robot.id) + " (also " + seen_ids[robot.id] + ")");
    seen_ids[robot.id] = name;
    robot.host = f.text("host", robot.host);
    robot.links = parse_links(f);

    const int n = robot.dof();
    const int p = plant::PlanarArmModel(n, s.gravity).num_parameters();
    auto sized = [&](const char* key, int size, const char* what) {
      Eigen::VectorXd v = f.vector(f.required(key), f.field(key));
      if (v.size() != size)
        fail(ctx, f[key], f.field(key),
             "has " + std::to_string(v.size()) + " values, expected " + std::to_string(size) +
                 " (" + what + ")");
      return v;
    };
    robot.q0 = sized("q0", n, "one per joint");
    robot.v0 = f.has("v0") ? sized("v0", n, "one per joint") : Eigen::VectorXd::Zero(n);
    robot.xhat0 = f.has("xhat0") ? sized("xhat0", n, "one per joint") : robot.q0;
    robot.vhat0 = f.has("vhat0") ? sized("vhat0", n, "one per joint") : Eigen::VectorXd::Zero(n);
    robot.ahat0 =
        sized("ahat0", p,
              s.gravity != 0.0 ? "n(n+1)/2 + n parameters with gravity" : "n(n+1)/2 parameters");
    robot.gains = parse_robot_gains(f, defaults, n, p);
    if (hardware_defaults)
      parse_hardware(Fields(ctx, hardware_defaults, "hardware", "hardware"), robot.hardware, n,
                     false);
    if (f.has("hardware"))
      parse_hardware(Fields(ctx, f["hardware"], f.field("hardware"), "hardware"), robot.hardware, n,
                     true);
    check_hardware(f, robot, s);
    s.robots.push_back(std::move(robot));
    robot_fields.push_back(f);
  }
  return robot_fields;
}

void parse_retraction(const Fields& top, const YAML::Node& root,
                      const std::vector<Fields>& robot_fields, Scenario& s) {
  const Context& ctx = top.ctx();
  YAML::Node node = top["retraction"];
  const int p0 = plant::PlanarArmModel(s.robots[0].dof(), s.gravity).num_parameters();
  if (!node) {
    // No center given: the common initial estimate is used when all robots share one.
    s.retraction.center = s.robots[0].ahat0;
  } else {
    Fields r(ctx, node, "retraction", "retraction");
    s.retraction.enabled = r.flag("enabled", s.retraction.enabled);
    s.retraction.lambda_lo = r.number("lambda_lo", s.retraction.lambda_lo);
    r.positive("lambda_lo", s.retraction.lambda_lo);
    s.retraction.lambda_hi = r.number("lambda_hi", s.retraction.lambda_hi);
    if (!(s.retraction.lambda_hi > s.retraction.lambda_lo))
      fail(ctx, r["lambda_hi"], r.field("lambda_hi"),
           "must be above lambda_lo (" + format_number(s.retraction.lambda_lo) + ")");
    s.retraction.bisection_iterations =
        r.int32("bisection_iterations", s.retraction.bisection_iterations);
    if (s.retraction.bisection_iterations < 1)
      fail(ctx, r["bisection_iterations"], r.field("bisection_iterations"), "must be >= 1");
    if (s.retraction.enabled) {
      s.retraction.center = r.vector(r.required("center"), r.field("center"));
    } else {
      s.retraction.center =
          r.has("center") ? r.vector(r["center"], r.field("center")) : s.robots[0].ahat0;
    }
    if (s.retraction.center.size() != p0)
      fail(ctx, r.has("center") ? r["center"] : node, r.field("center"),
           "has " + std::to_string(s.retraction.center.size()) + " values, expected " +
               std::to_string(p0) + " (one per parameter)");
  }
  if (!s.retraction.enabled) return;
  for (std::size_t r = 0; r < s.robots.size(); ++r) {
    const plant::PlanarArmModel model(s.robots[r].dof(), s.gravity);
    if (model.num_parameters() != p0)
      fail(ctx, robot_fields[r]["links"], robot_fields[r].field("links"),
           "with the retraction enabled all robots need the same number of joints (the "
           "retraction center has " +
               std::to_string(p0) + " parameters)");
    const Property1Set set(model, s.retraction.lambda_lo, s.retraction.lambda_hi);
    if (!set.contains(s.retraction.center)) {
      const YAML::Node where = node && node["center"] ? node["center"] : root;
      fail(ctx, where, "retraction.center",
           "is not inside the Property-1 set of robot " + std::to_string(s.robots[r].id) +
               " (eigenvalue margin " + format_number(set.margin(s.retraction.center)) + ")");
    }
  }
}

/// graph.network.trace: the sample each receiver used at each step of a recorded run
/// (its network.csv), one list per edge of this scenario.
void load_replay(const Fields& n, Scenario& s) {
  const auto where = [&](const std::string& problem) {
    fail(n.ctx(), n["trace"], n.field("trace"), problem);
  };
  std::string folder = s.network_replay;
  if (folder[0] != '/') folder = scenario_folder(n.ctx()) + folder;
  const std::string path = folder + "/network.csv";
  std::ifstream in(path);
  if (!in) where("cannot open '" + path + "' (a run with output.network_trace: true writes it)");
  std::map<std::pair<int, int>, std::size_t> index;
  std::vector<std::shared_ptr<std::vector<std::int64_t>>> used(s.edges.size());
  for (std::size_t e = 0; e < s.edges.size(); ++e) {
    index[{s.edges[e].from, s.edges[e].to}] = e;
    used[e] = std::make_shared<std::vector<std::int64_t>>();
  }
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (line_number == 1) {
      if (line.rfind("step,from,to,used", 0) != 0)
        where("'" + path + "' does not start with the header step,from,to,used,...");
      continue;
    }
    long long step = 0, used_sample = 0;
    int from = 0, to = 0;
    const std::string at = path + " line " + std::to_string(line_number) + ": ";
    if (std::sscanf(line.c_str(), "%lld,%d,%d,%lld", &step, &from, &to, &used_sample) != 4)
      where(at + "expected step,from,to,used numbers, got '" + line + "'");
    const auto found = index.find({from, to});
    if (found == index.end())
      where(at + "edge " + std::to_string(from) + " -> " + std::to_string(to) +
            " is not in this scenario's graph");
    std::vector<std::int64_t>& list = *used[found->second];
    const EdgeSpec& edge = s.edges[found->second];
    if (step != std::int64_t(list.size()))
      where(at + "expected step " + std::to_string(list.size()) + " of edge " +
            std::to_string(from) + " -> " + std::to_string(to) + ", got " + std::to_string(step));
    if (used_sample > step - edge.delay_steps)
      where(at + "sample " + std::to_string(used_sample) + " used at step " + std::to_string(step) +
            " is newer than the delay of " + std::to_string(edge.delay_steps) +
            " steps allows (a different scenario?)");
    if (!list.empty() && used_sample < list.back())
      where(at + "the sample used went back from " + std::to_string(list.back()) + " to " +
            std::to_string(used_sample));
    list.push_back(used_sample);
  }
  for (std::size_t e = 0; e < s.edges.size(); ++e) {
    if (std::int64_t(used[e]->size()) < s.steps + 1)
      where("'" + path + "' is short: edge " + std::to_string(s.edges[e].from) + " -> " +
            std::to_string(s.edges[e].to) + " has " + std::to_string(used[e]->size()) +
            " steps, this scenario runs steps 0.." + std::to_string(s.steps));
    s.edges[e].network.replay = used[e];
  }
}

void parse_graph(const Fields& top, Scenario& s) {
  const Context& ctx = top.ctx();
  Fields g(ctx, top.required("graph"), "graph", "graph");
  const EdgeSpec defaults;
  const double weight = g.number("weight", defaults.weight);
  g.positive("weight", weight);
  const double delay = g.number("delay", defaults.delay);
  g.non_negative("delay", delay);
  const std::int64_t seed = g.integer("network_seed", std::int64_t(s.network_seed));
  if (seed < 0) fail(ctx, g["network_seed"], g.field("network_seed"), "must be >= 0");
  s.network_seed = std::uint64_t(seed);
  NetworkSpec network;
  if (g.has("network")) {
    Fields n(ctx, g["network"], g.field("network"), "network");
    if (n.has("trace")) {
      for (const char* key : {"jitter", "variation", "loss"})
        if (n.has(key))
          fail(ctx, n[key], n.field(key),
               "graph.network.trace replays a run's network: it takes no model besides");
      s.network_replay = n.text("trace", "");
      if (s.network_replay.empty())
        fail(ctx, n["trace"], n.field("trace"), "must name a run folder");
    }
    parse_network(n, network, s, true);
  }
  const YAML::Node edges = g.required("edges");
  if (!edges.IsSequence()) fail(ctx, edges, "graph.edges", "expected a list of edges");
  std::set<int> ids;
  for (const RobotSpec& robot : s.robots) ids.insert(robot.id);
  std::set<std::pair<int, int>> seen;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const std::string name = "graph.edges[" + std::to_string(e) + "]";
    EdgeSpec edge = parse_edge(ctx, edges[e], name, weight, delay, network, s);
    for (int id : {edge.from, edge.to})
      if (!ids.count(id))
        fail(ctx, edges[e], name, "robot " + std::to_string(id) + " is not in robots");
    if (edge.from == edge.to)
      fail(ctx, edges[e], name, "self loop on robot " + std::to_string(edge.from));
    if (!seen.insert({edge.from, edge.to}).second)
      fail(ctx, edges[e], name,
           "duplicate edge " + std::to_string(edge.from) + " -> " + std::to_string(edge.to));
    edge.delay_steps = whole_steps(g, "delay", edge.delay, s.step, edges[e], name + ".delay");
    const RobotSpec& a = s.robots[std::size_t(s.robot_index(edge.from))];
    const RobotSpec& b = s.robots[std::size_t(s.robot_index(edge.to))];
    if (a.dof() != b.dof())
      fail(ctx, edges[e], name,
           "robots " + std::to_string(edge.from) + " (" + std::to_string(a.dof()) +
               " joints) and " + std::to_string(edge.to) + " (" + std::to_string(b.dof()) +
               " joints) cannot agree on a joint position");
    s.edges.push_back(edge);
  }
  std::sort(s.edges.begin(), s.edges.end(), [](const EdgeSpec& x, const EdgeSpec& y) {
    return std::make_pair(x.to, x.from) < std::make_pair(y.to, y.from);
  });
  if (!s.network_replay.empty())
    load_replay(Fields(ctx, g["network"], g.field("network"), "network"), s);
}

void parse_output(const Fields& top, Scenario& s) {
  if (!top.has("output")) return;
  const Context& ctx = top.ctx();
  Fields o(ctx, top["output"], "output", "output");
  s.output.every = o.integer("every", s.output.every);
  if (s.output.every < 1) fail(ctx, o["every"], "output.every", "must be >= 1");
  s.output.network_trace = o.flag("network_trace", s.output.network_trace);
  s.output.convergence_tolerance =
      o.number("convergence_tolerance", s.output.convergence_tolerance);
  o.positive("convergence_tolerance", s.output.convergence_tolerance);
  s.output.mcap = o.flag("mcap", s.output.mcap);
  if (!o.has("checkpoints")) return;
  const YAML::Node list = o["checkpoints"];
  Eigen::VectorXd times = o.vector(list, "output.checkpoints");
  for (Eigen::Index i = 0; i < times.size(); ++i) {
    const std::string name = "output.checkpoints[" + std::to_string(i) + "]";
    const double t = times[i];
    if (t < 0.0 || t > s.horizon() * (1 + 1e-12))
      fail(ctx, list[std::size_t(i)], name,
           format_number(t) + " s is outside [0, horizon = " + format_number(s.horizon()) + " s]");
    const std::int64_t k = whole_steps(o, "checkpoints", t, s.step, list[std::size_t(i)], name);
    if (k % s.output.every != 0 && k != s.steps)
      fail(ctx, list[std::size_t(i)], name,
           "is not on a written row (output.every = " + std::to_string(s.output.every) + " steps)");
    s.output.checkpoints.push_back(t);
  }
}

void parse_hosts(const Fields& top, const std::vector<Fields>& robot_fields, Scenario& s) {
  const Context& ctx = top.ctx();
  if (top.has("hosts")) {
    const YAML::Node hosts = top["hosts"];
    if (!hosts.IsSequence()) fail(ctx, hosts, "hosts", "expected a list of hosts");
    std::set<std::string> names;
    std::map<std::string, std::string> host_at;  // address -> the first host's name
    for (std::size_t i = 0; i < hosts.size(); ++i) {
      Fields h(ctx, hosts[i], "hosts[" + std::to_string(i) + "]", "hosts[]");
      HostSpec host;
      host.name = h.to_text(h.required("name"), h.field("name"));
      host.address = h.to_text(h.required("address"), h.field("address"));
      if (!parse_ipv4(host.address))
        fail(ctx, h["address"], h.field("address"), "expected an IPv4 address");
      if (net::is_multicast(host.address))
        fail(ctx, h["address"], h.field("address"), "multicast addresses are not allowed");
      if (!names.insert(host.name).second)
        fail(ctx, h["name"], h.field("name"), "duplicate host '" + host.name + "'");
      // Each host numbers its processes' DDS ports from the same base, so two hosts at one
      // address would take the same ports (docs/architecture.md, "Several machines").
      if (const auto [at, fresh] = host_at.emplace(host.address, host.name); !fresh)
        fail(ctx, h["address"], h.field("address"),
             host.address + " is also the address of host '" + at->second +
                 "': each host needs its own (two hosts on one machine: give each a network "
                 "namespace, as launch/scenarios/two-hosts.yaml says)");
      // Both go to ssh as single arguments: no option (a leading '-'), blank or control
      // character, so that a scenario can never smuggle an ssh option or a second word in.
      auto plain_word = [](const std::string& text) {
        return !text.empty() && text[0] != '-' &&
               std::none_of(text.begin(), text.end(),
                            [](char c) { return (unsigned char)c <= ' ' || c == 0x7f; });
      };
      if (h.has("ssh")) {
        host.ssh = h.to_text(h["ssh"], h.field("ssh"));
        if (!plain_word(host.ssh))
          fail(ctx, h["ssh"], h.field("ssh"),
               "expected an OpenSSH destination such as user@host or a ssh_config alias (one "
               "word, not starting with '-'), got '" +
                   host.ssh + "'");
      }
      if (h.has("prefix")) {
        host.prefix = h.to_text(h["prefix"], h.field("prefix"));
        if (!plain_word(host.prefix) || host.prefix[0] != '/' ||
            host.prefix.find_first_of("'\"\\$`;&|<>*?()") != std::string::npos)
          fail(ctx, h["prefix"], h.field("prefix"),
               "expected an absolute path without blanks or shell characters, got '" + host.prefix +
                   "'");
        if (!h.has("ssh"))
          fail(ctx, h["prefix"], h.field("prefix"), "only a host reached by ssh has a prefix");
      }
      s.hosts.push_back(host);
    }
  }
  s.clock_host = top.text("clock_host", s.hosts.empty() ? "" : s.hosts[0].name);
  auto host_known = [&](const std::string& name) {
    return std::any_of(s.hosts.begin(), s.hosts.end(),
                       [&](const HostSpec& h) { return h.name == name; });
  };
  if (!s.clock_host.empty() && !host_known(s.clock_host))
    fail(ctx, top["clock_host"], "clock_host", "host '" + s.clock_host + "' is not in hosts");
  for (std::size_t r = 0; r < s.robots.size(); ++r)
    if (!s.robots[r].host.empty() && !host_known(s.robots[r].host))
      fail(ctx, robot_fields[r]["host"], robot_fields[r].field("host"),
           "host '" + s.robots[r].host + "' is not in hosts");
}

/// The whole file, section by section; every default comes from the structs' initialisers.
Scenario parse(const Context& ctx, const YAML::Node& root, const std::string& text) {
  if (!root || root.IsNull()) throw ScenarioError(ctx.file, 1, 1, "", "the file is empty");
  Fields top(ctx, root, "", "(top level)");
  Scenario s;
  s.source_file = ctx.file;
  s.source_text = text;
  s.name = top.to_text(top.required("name"), "name");
  if (s.name.empty()) fail(ctx, top["name"], "name", "must not be empty");
  s.description = top.text("description", s.description);
  parse_time(top, s);
  s.gravity = top.number("gravity", s.gravity);
  top.non_negative("gravity", s.gravity);
  parse_control(top, s);
  const ControllerDefaults defaults = parse_controller(top);
  const std::vector<Fields> robot_fields = parse_robots(top, defaults, top["hardware"], s);
  parse_retraction(top, root, robot_fields, s);
  parse_graph(top, s);
  parse_output(top, s);
  parse_hosts(top, robot_fields, s);
  if (top.has("security")) {
    Fields sec(ctx, top["security"], "security", "security");
    s.security.enabled = sec.flag("enabled", false);
    s.security.dir = sec.text("dir", "");
  }
  return s;
}
}  // namespace

bool Scenario::has_network_model() const {
  return std::any_of(edges.begin(), edges.end(),
                     [](const EdgeSpec& e) { return !e.network.empty(); });
}

int Scenario::robot_index(int id) const {
  for (std::size_t i = 0; i < robots.size(); ++i)
    if (robots[i].id == id) return int(i);
  throw std::out_of_range("scenario '" + name + "' has no robot " + std::to_string(id));
}

std::vector<EdgeSpec> Scenario::in_edges(int id) const {
  std::vector<EdgeSpec> result;
  for (const EdgeSpec& e : edges)
    if (e.to == id) result.push_back(e);
  return result;  // edges are sorted by (to, from): ascending sender
}

RobotSetup resolve_robot(const Scenario& scenario, int id) {
  const RobotSpec& robot = scenario.robots.at(std::size_t(scenario.robot_index(id)));
  RobotSetup setup(id, plant::PlanarArmModel(robot.dof(), scenario.gravity));
  setup.links = robot.links;
  setup.true_parameters = plant::physical_parameters(setup.model, robot.links);
  setup.gains = robot.gains;
  setup.q0 = robot.q0;
  setup.v0 = robot.v0;
  setup.xhat0 = robot.xhat0;
  setup.vhat0 = robot.vhat0;
  setup.ahat0 = robot.ahat0;
  for (const EdgeSpec& edge : scenario.in_edges(id))
    setup.in_edges.push_back(
        InEdge{edge.from, edge.weight, edge.delay_steps, edge.network, scenario.network_seed});
  setup.step = scenario.step;
  setup.retraction = scenario.retraction;
  setup.control = scenario.control;
  setup.hardware = robot.hardware;
  return setup;
}

std::vector<RobotSetup> resolve_robots(const Scenario& scenario) {
  std::vector<RobotSetup> setups;
  for (const RobotSpec& robot : scenario.robots)
    setups.push_back(resolve_robot(scenario, robot.id));
  return setups;
}

Digraph Scenario::graph() const {
  Digraph g(int(robots.size()));
  for (const EdgeSpec& e : edges) g.add_edge(robot_index(e.from), robot_index(e.to), e.weight);
  return g;
}

Scenario load_scenario_string(const std::string& yaml, const std::string& name,
                              std::int64_t max_steps) {
  if (max_steps < 1 || max_steps > kLargestMaxSteps)
    throw ScenarioError(name, 0, 0, "",
                        "--max-steps must be between 1 and " + std::to_string(kLargestMaxSteps) +
                            ", got " + std::to_string(max_steps));
  Context ctx{name, max_steps};
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ScenarioError(name, e.mark.line + 1, e.mark.column + 1, "", "YAML syntax: " + e.msg);
  }
  return parse(ctx, root, yaml);
}

Scenario load_scenario_file(const std::string& path, std::int64_t max_steps) {
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) {
    if (errno == ENOENT) throw ScenarioError(path, 0, 0, "", "cannot open the file");
    throw ScenarioError(path, 0, 0, "",
                        std::string("cannot open the file: ") + std::strerror(errno));
  }
  if (S_ISDIR(info.st_mode))
    throw ScenarioError(path, 0, 0, "", "is a directory, not a scenario file");
  if (!S_ISREG(info.st_mode))
    throw ScenarioError(path, 0, 0, "",
                        std::string("is not a regular file (") +
                            (S_ISFIFO(info.st_mode)   ? "a FIFO"
                             : S_ISSOCK(info.st_mode) ? "a socket"
                             : S_ISCHR(info.st_mode)  ? "a character device"
                                                      : "a device") +
                            "); give a scenario YAML file");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw ScenarioError(path, 0, 0, "",
                        std::string("cannot read the file: ") + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  return load_scenario_string(text.str(), path, max_steps);
}

std::string scenario_hash(const Scenario& scenario) {
  std::uint64_t hash = 14695981039346656037ull;
  for (unsigned char c : scenario.source_text) {
    hash ^= c;
    hash *= 1099511628211ull;
  }
  char buffer[17];
  std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(hash));
  return buffer;
}

}  // namespace consensus::scenario
