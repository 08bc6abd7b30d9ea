#include "consensus/scenario/preflight.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <sstream>

#include "consensus/method/graph.hpp"
#include "consensus/method/safeguards.hpp"
#include "consensus/plant/planar_arm.hpp"

using consensus::method::ControllerGains;
using consensus::method::ControlMode;
using consensus::method::Digraph;
using consensus::method::Property1Set;
using consensus::method::RobotSetup;
using consensus::method::SignFunction;

namespace consensus::scenario {

namespace {

std::string num(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.4g", value);
  return buffer;
}

std::string ms(double seconds) { return num(seconds * 1e3) + " ms"; }

std::string id_list(const std::vector<int>& ids) {
  std::string text;
  for (int id : ids) text += (text.empty() ? "" : ", ") + std::to_string(id);
  return text.empty() ? "none" : text;
}

std::string vector_text(const Eigen::VectorXd& v) {
  std::string text = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) text += (i ? ", " : "") + num(v[i]);
  return text + "]";
}

// Round-off of the eigen solver (-1e-17, 1e-16 i) would otherwise show up as noise.
std::string complex_text(std::complex<double> z) {
  const double re = std::abs(z.real()) < 1e-12 ? 0.0 : z.real();
  const double im = std::abs(z.imag()) < 1e-12 ? 0.0 : z.imag();
  if (im == 0.0) return num(re);
  return num(re) + (im > 0 ? "+" : "-") + num(std::abs(im)) + "i";
}

GraphProperties graph_properties(const Scenario& s) {
  const Digraph graph = s.graph();
  GraphProperties g;
  for (const EdgeSpec& e : s.edges) g.max_delay = std::max(g.max_delay, e.delay);
  for (int index : graph.roots()) g.roots.push_back(s.robots[std::size_t(index)].id);
  g.spanning_tree = graph.has_spanning_tree();
  g.strongly_connected = graph.strongly_connected();
  if (graph.size() <= kMaxRobotsForEigenvalues)
    g.laplacian_eigenvalues = graph.laplacian_eigenvalues();
  if (g.spanning_tree) g.gamma = graph.left_null_vector();
  g.max_degree = graph.max_degree();
  return g;
}

/// What the network models of docs/networks.md mean for the theorems: the range of each edge's
/// delay, where the paper's constant-delay theorem stops covering a run, and loss that makes no
/// sense. `add(severity, code, message, robot)` records a finding.
template <class Add>
void network_findings(const Scenario& s, bool realtime, const GraphProperties& g, Add&& add) {
  if (!s.has_network_model()) return;
  if (realtime)
    add(Severity::Error, check_code::kNetworkRealtime,
        "network models are for lockstep runs: a real-time run has the network it has (record "
        "it with output.network_trace and replay it in consensus-sim)",
        0);
  double largest = 0.0;
  bool varying = false, lossy = false;
  for (const EdgeSpec& e : s.edges) {
    if (e.network.empty()) continue;
    const std::string edge = "edge " + std::to_string(e.from) + " -> " + std::to_string(e.to);
    if (e.network.replay) {
      std::int64_t oldest = 0;
      for (std::size_t k = 0; k < e.network.replay->size(); ++k)
        oldest = std::max<std::int64_t>(oldest, std::int64_t(k) - (*e.network.replay)[k]);
      largest = std::max(largest, double(oldest) * s.step);
      varying = true;
      add(Severity::Info, check_code::kNetworkDelayRange,
          edge + ": replays " + s.network_replay + ", sample ages up to " +
              num(double(oldest) * s.step) + " s",
          e.to);
      continue;
    }
    const std::int64_t extra =
        std::int64_t(std::ceil(e.network.largest_extra_delay() / s.step - 1e-9));
    const double top = double(e.delay_steps + std::max<std::int64_t>(extra, 0)) * s.step;
    const double loss = e.network.loss.stationary_loss();
    varying = varying || extra > 0;
    lossy = lossy || loss > 0.0;
    largest = std::max(largest, top);
    add(Severity::Info, check_code::kNetworkDelayRange,
        edge + ": delay " + (top > e.delay ? num(e.delay) + " .. " + num(top) : num(e.delay)) +
            " s" + (loss > 0.0 ? ", long-run loss " + num(100 * loss) + " %" : std::string()),
        e.to);
    if (loss >= 1.0)
      add(Severity::Error, check_code::kNetworkDeliversNothing,
          edge + " loses every sample in the long run (loss " + num(100 * loss) +
              " %): the robot never hears this neighbour; remove the edge instead",
          e.to);
  }
  if (varying)
    add(Severity::Warning, check_code::kNetworkTimeVarying,
        "time-varying delays up to " + num(largest) +
            " s: the paper's Theorem 2 is proved for constant delays only; bounded "
            "time-varying delays are covered for related position-only consensus laws, not "
            "for this adaptive observer (docs/networks.md, \"What the theory covers\")",
        0);
  if (lossy)
    add(Severity::Warning, check_code::kNetworkLoss,
        "lost samples: the controller holds the newest sample that arrived, so a burst of "
        "losses makes the delay grow with it, without a bound a theorem could use "
        "(docs/networks.md)",
        0);
  if ((varying || lossy) && !g.strongly_connected)
    add(Severity::Error, check_code::kNetworkNotStronglyConnected,
        "a network model delays samples on a graph that is not strongly connected: Theorem 2 "
        "needs strong connectivity and Theorem 1 allows no delays",
        0);
}

StepEstimate step_estimate(const Scenario& s) {
  StepEstimate e;
  e.step = s.step;
  for (const RobotSpec& robot : s.robots) {
    const ControllerGains& g = robot.gains;
    // The retraction keeps lambda_min(H_hat) >= lambda_lo; without it only the floor does.
    const double bound = s.retraction.enabled ? s.retraction.lambda_lo : g.eigen_floor;
    const double controller = g.K.maxCoeff() / bound;
    const double observer = g.sign == SignFunction::Smooth ? g.sign_slope * g.lambda1 / 2 : 0.0;
    e.exact_sign = e.exact_sign || g.sign == SignFunction::Exact;
    if (controller > e.controller_mode) {
      e.controller_mode = controller;
      e.inertia_bound = bound;
    }
    e.observer_mode = std::max(e.observer_mode, observer);
  }
  e.fastest_mode = std::max(e.observer_mode, e.controller_mode);
  e.h_max = kRk4RealAxisLimit / e.fastest_mode;
  if (s.control.mode == ControlMode::Sampled) {
    e.sampled = true;
    e.period = s.step;
    e.step = s.step / double(s.control.observer_substeps);
    for (const RobotSetup& robot : resolve_robots(s)) {
      // lambda_min of the true H over the configurations that bound it (Property1Set's).
      const Property1Set truth(robot.model, std::numeric_limits<double>::min(),
                               std::numeric_limits<double>::max());
      const double lambda_min = truth.margin(robot.true_parameters);
      const double mode = robot.gains.K.maxCoeff() / lambda_min;
      if (mode > e.hold_mode) {
        e.hold_mode = mode;
        e.hold_robot = robot.id;
      }
    }
  }
  return e;
}

}  // namespace

const char* severity_name(Severity severity) {
  switch (severity) {
    case Severity::Info:
      return "info";
    case Severity::Warning:
      return "warning";
    case Severity::Error:
      return "error";
  }
  return "?";
}

int PreflightReport::count(Severity severity) const {
  return int(std::count_if(findings.begin(), findings.end(),
                           [&](const Finding& f) { return f.severity == severity; }));
}

const Finding* PreflightReport::find(const std::string& code) const {
  for (const Finding& f : findings)
    if (f.code == code) return &f;
  return nullptr;
}

PreflightReport preflight(const Scenario& s, bool realtime) {
  PreflightReport r;
  r.scenario = s.name;
  r.source_file = s.source_file;
  r.robots = int(s.robots.size());
  r.edges = int(s.edges.size());
  auto add = [&](Severity severity, const char* code, std::string message, int robot = 0) {
    r.findings.push_back({severity, code, std::move(message), robot});
  };

  if (realtime) {
    if (s.control.mode != ControlMode::Sampled)
      add(Severity::Error, check_code::kRealtimeContinuous,
          "real time needs sampled-data control (control: {mode: sampled}): a continuous "
          "controller cannot run against the wall clock");
    // Sample k of a neighbour exists only once its cycle k began, so with no delay it can
    // never be there when cycle k starts: the newest earlier one stands in, every step.
    for (const EdgeSpec& e : s.edges)
      if (e.delay_steps == 0)
        add(Severity::Warning, check_code::kRealtimeZeroDelay,
            "edge " + std::to_string(e.from) + " -> " + std::to_string(e.to) +
                " has no delay: in real time each of its samples is at least one period (" +
                num(s.step) +
                " s) late and counted late; a delay of one step plus the network "
                "latency keeps it on time",
            e.to);
  }

  // One robot has no neighbour: it runs (a test of one arm, its observer and its link), but
  // no consensus is reached or tested, and the spread is 0 from the start.
  if (s.robots.size() == 1)
    add(Severity::Warning, check_code::kSingleRobot,
        "the scenario has one robot: it has no neighbour to agree with, so the run tests its "
        "arm, observer and controller but no consensus (the spread is 0 throughout)",
        s.robots[0].id);

  // Graph and theorems.
  r.graph = graph_properties(s);
  const GraphProperties& g = r.graph;
  r.theorem1 = g.spanning_tree && !g.has_delays();
  r.theorem2 = g.strongly_connected;
  if (r.theorem1)
    add(Severity::Info, check_code::kTheorem1,
        "Theorem 1 applies: the graph has a spanning tree (root " + id_list(g.roots) +
            ") and no delays");
  if (r.theorem2)
    add(Severity::Info, check_code::kTheorem2,
        "Theorem 2 applies: the graph is strongly connected" +
            (g.has_delays() ? " (delays up to " + num(g.max_delay) + " s)" : std::string()) +
            (s.has_network_model() ? "; for the constant base delays only, see the network findings"
                                   : std::string()));
  if (!g.spanning_tree)
    add(Severity::Error, check_code::kNoSpanningTree,
        "the graph has no spanning tree (no robot reaches all others): neither theorem applies "
        "and the robots cannot all agree");
  if (g.has_delays() && !g.strongly_connected)
    add(Severity::Error, check_code::kDelaysNotStronglyConnected,
        "delays up to " + num(g.max_delay) +
            " s on a graph that is not strongly connected: Theorem 2 needs strong connectivity "
            "and Theorem 1 allows no delays");

  network_findings(s, realtime, g, add);
  if (s.has_network_model()) r.theorem1 = false;  // the model's extra delays are delays

  // Initial conditions: (C1), and the patch condition (C2)/(C3) of SPEC 3.2.
  r.max_c2_ratio = 0.0;
  for (const RobotSpec& robot : s.robots) {
    const std::string who = "robot " + std::to_string(robot.id) + ": ";
    const double c1 = (robot.xhat0 - robot.q0).cwiseAbs().maxCoeff();
    r.max_c1_deviation = std::max(r.max_c1_deviation, c1);
    if (c1 != 0.0)
      add(Severity::Warning, check_code::kC1,
          who + "(C1) violated: xhat0 != q0 (max |xhat0 - q0| = " + num(c1) +
              " rad); the sign term saturates until |xhat - q| reaches the boundary layer",
          robot.id);
    const double c2 = (robot.vhat0 - robot.v0).cwiseAbs().maxCoeff();
    const double ratio = c2 / robot.gains.lambda1;
    r.max_c2_ratio = std::max(r.max_c2_ratio, ratio);
    if (!(ratio < 1.0))
      add(Severity::Warning, check_code::kC2,
          who + "(C2)/(C3) violated: max |vhat0 - v0| = " + num(c2) +
              " rad/s is not below lambda1 = " + num(robot.gains.lambda1) +
              " (the observer starts outside the sliding patch)",
          robot.id);
  }

  // Step against the stiffness estimate (SPEC 7) and the exact sign (SPEC 8.3).
  r.step = step_estimate(s);
  const StepEstimate& e = r.step;
  const std::string limit = "RK4 limit h_max = 2.785/|lambda| = " + ms(e.h_max) +
                            " for the fastest mode |lambda| ~ " + num(e.fastest_mode) + " 1/s";
  const std::string h_text =
      e.sampled ? "the controller's integration step (period / observer_substeps) " + ms(e.step)
                : "step h = " + ms(e.step);
  if (e.step > e.h_max && s.retraction.enabled)
    add(Severity::Error, check_code::kStepUnstable,
        h_text + " is above the " + limit +
            (e.sampled ? "; raise control.observer_substeps" : "; reduce h"));
  else if (e.step > e.h_max)
    // Without the retraction only the eigenvalue floor bounds lambda_min(H_hat): a worst case
    // that nominal runs never reach (SPEC 8.3: case 2 without safeguard converges at 1 ms).
    add(Severity::Warning, check_code::kStepUnstable,
        h_text + " is above the worst-case " + limit +
            " (the retraction is off, so only the eigenvalue floor bounds the estimated "
            "inertia); watch the transient");
  else if (e.step > e.h_max / 2)
    add(Severity::Warning, check_code::kStepMargin,
        h_text + " is above h_max/2 = " + ms(e.h_max / 2) + " (" + limit +
            "): little margin in the transient");
  if (e.sampled) {
    const double product = e.hold_mode * e.period;
    const std::string hold = "robot " + std::to_string(e.hold_robot) +
                             ": the torque held over T = " + ms(e.period) +
                             " meets its fastest mode K/lambda_min(H) = " + num(e.hold_mode) +
                             " 1/s, product " + num(product);
    // A warning, not an error: the estimate is the linear first-order one (measured: case 2
    // at 250 Hz, product 2.6, diverges with T = 1 s delays but converges with T = 0.02 s).
    if (product >= 2.0)
      add(Severity::Warning, check_code::kHoldUnstable,
          hold +
              " >= 2: the zero-order hold likely makes that mode unstable; raise the control "
              "rate",
          e.hold_robot);
    else if (product >= 1.0)
      add(Severity::Warning, check_code::kHoldMargin,
          hold +
              " >= 1: the held torque overshoots that mode every period; expect a slower, "
              "rougher transient",
          e.hold_robot);
  }
  if (e.exact_sign && s.step > kExactSignMaxStep)
    add(Severity::Warning, check_code::kExactSignStep,
        "the exact sign needs h <= " + ms(kExactSignMaxStep) + " (SPEC 8.3), h = " + ms(s.step) +
            ": expect chattering torques");

  // Property 1: the theorems assume the true inertia inside the bounds the retraction enforces.
  r.min_parameter_margin = std::numeric_limits<double>::infinity();
  for (const RobotSetup& robot : resolve_robots(s)) {
    const Property1Set set(robot.model, s.retraction.lambda_lo, s.retraction.lambda_hi);
    const Eigen::VectorXd& a = robot.true_parameters;
    const double margin = set.margin(a);
    r.min_parameter_margin = std::min(r.min_parameter_margin, margin);
    if (!set.contains(a))
      add(Severity::Warning, check_code::kParameters,
          "robot " + std::to_string(robot.id) + ": true parameters " + vector_text(a) +
              " are outside the Property-1 set P (lambda_lo = " + num(s.retraction.lambda_lo) +
              ", lambda_hi = " + num(s.retraction.lambda_hi) + ", margin " + num(margin) +
              "): the retraction keeps ahat away from them",
          robot.id);
  }
  return r;
}

std::string format_report(const PreflightReport& r) {
  std::ostringstream out;
  const GraphProperties& g = r.graph;
  const StepEstimate& e = r.step;
  auto row = [&](const std::string& key, const std::string& value) {
    char buffer[48];
    std::snprintf(buffer, sizeof buffer, "  %-36s ", key.c_str());
    out << buffer << value << "\n";
  };
  auto yes = [](bool b) { return std::string(b ? "yes" : "no"); };
  auto robots_failing = [&](const char* code) {
    std::vector<int> ids;
    for (const Finding& f : r.findings)
      if (f.code == code) ids.push_back(f.robot);
    return ids;
  };

  out << "Pre-flight check: " << r.scenario << " (" << r.source_file << "), " << r.robots
      << " robots, " << r.edges << " edges\n";
  out << "Graph\n";
  row("roots", id_list(g.roots));
  row("spanning tree", yes(g.spanning_tree));
  row("strongly connected", yes(g.strongly_connected));
  std::string eig;
  for (const auto& z : g.laplacian_eigenvalues) eig += (eig.empty() ? "" : ", ") + complex_text(z);
  if (r.robots > kMaxRobotsForEigenvalues)
    eig = "not computed above " + std::to_string(kMaxRobotsForEigenvalues) +
          " robots (O(N^3); no finding depends on them)";
  row("Laplacian eigenvalues", eig);
  row("gamma (gamma' L = 0, sum 1)", g.gamma ? vector_text(*g.gamma) : "none (no spanning tree)");
  row("D (max degree)", num(g.max_degree));
  row("max delay", g.has_delays() ? num(g.max_delay) + " s" : "none");
  out << "Theorems\n";
  row("Theorem 1 (spanning tree, no delays)",
      r.theorem1 ? "applies"
                 : std::string("does not apply: ") +
                       (g.spanning_tree ? "there are delays" : "no spanning tree"));
  row("Theorem 2 (strongly connected)",
      r.theorem2 ? "applies" : "does not apply: not strongly connected");
  out << "Initial conditions\n";
  const auto c1 = robots_failing(check_code::kC1), c2 = robots_failing(check_code::kC2);
  row("(C1) xhat0 = q0", c1.empty() ? "holds" : "violated by robot " + id_list(c1));
  row("(C2)/(C3) |vhat0 - v0| < lambda1",
      (c2.empty() ? "holds" : "violated by robot " + id_list(c2)) + " (worst ratio " +
          num(r.max_c2_ratio) + ")");
  out << "Step (SPEC 7 stiffness estimate)\n";
  row("observer mode a lambda1/2",
      e.observer_mode > 0 ? num(e.observer_mode) + " 1/s" : "none (exact sign)");
  row("controller mode max K/lambda_min",
      num(e.controller_mode) + " 1/s (lambda_min >= " + num(e.inertia_bound) + ")");
  row("RK4 h_max = 2.785/|lambda|", ms(e.h_max) + " (|lambda| = " + num(e.fastest_mode) + " 1/s)");
  row("step h", ms(e.step) + " (h_max/h = " + num(e.h_max / e.step) + ")");
  out << "Property 1\n";
  const auto p = robots_failing(check_code::kParameters);
  row("true parameters inside P", (p.empty() ? "yes" : "no, robot " + id_list(p)) +
                                      " (worst margin " + num(r.min_parameter_margin) + ")");
  out << "Findings\n";
  for (const Finding& f : r.findings) {
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "  %-8s %-30s ", severity_name(f.severity),
                  f.code.c_str());
    out << buffer << f.message << "\n";
  }
  const int errors = r.count(Severity::Error), warnings = r.count(Severity::Warning);
  out << "Verdict: "
      << (errors     ? "ERRORS (a theorem's assumptions are broken)"
          : warnings ? "OK with warnings"
                     : "OK")
      << ", " << errors << " error(s), " << warnings << " warning(s)\n";
  return out.str();
}

namespace {
// One write per line, so that lines of processes sharing a terminal never interleave.
void print_line(const std::string& line) {
  const std::string text = line + "\n";
  std::cerr.write(text.data(), std::streamsize(text.size()));
}
}  // namespace

bool preflight_gate(const Scenario& scenario, bool ignore_errors, const std::string& program,
                    bool realtime) {
  const PreflightReport report = preflight(scenario, realtime);
  for (const Finding& finding : report.findings)
    if (finding.severity != Severity::Info)
      print_line(program + ": " + severity_name(finding.severity) + ": " + finding.message + " [" +
                 finding.code + "]");
  if (report.ok() || ignore_errors) return true;
  print_line(program + ": refusing to run '" + scenario.name +
             "': it breaks the method's assumptions (see consensus-check; --ignore-check runs it "
             "anyway)");
  return false;
}

}  // namespace consensus::scenario
