// Tests of the pre-flight check (consensus-check) on the three paper scenarios and on broken
// copies of them: each broken copy changes one thing in the YAML text and must produce exactly
// the finding (code, severity, message) that names it.
#include <gtest/gtest.h>

#include <complex>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "consensus/scenario/preflight.hpp"
#include "consensus/scenario/scenario.hpp"

using consensus::scenario::Finding;
using consensus::scenario::PreflightReport;
using consensus::scenario::Severity;
namespace check_code = consensus::scenario::check_code;
using consensus::scenario::format_report;
using consensus::scenario::load_scenario_file;
using consensus::scenario::load_scenario_string;

namespace consensus {
namespace {

std::string scenario_path(const std::string& name) {
  return std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/" + name + ".yaml";
}

std::string scenario_text(const std::string& name) {
  std::ifstream in(scenario_path(name));
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// Replaces the one occurrence of `from`; a missing or repeated pattern is a broken test.
std::string replace_once(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "pattern not found: " << from;
  if (at == std::string::npos) return text;
  EXPECT_EQ(text.find(from, at + 1), std::string::npos) << "pattern not unique: " << from;
  return text.replace(at, from.size(), to);
}

PreflightReport check(const std::string& yaml) {
  return preflight(load_scenario_string(yaml, "modified.yaml"));
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// The finding with `code` exists, has `severity` and its message contains `part`.
void expect_finding(const PreflightReport& r, const char* code, Severity severity,
                    const std::string& part) {
  const Finding* f = r.find(code);
  ASSERT_NE(f, nullptr) << "no finding " << code << " in\n" << format_report(r);
  EXPECT_EQ(f->severity, severity) << code;
  EXPECT_TRUE(contains(f->message, part)) << f->message << "\n  does not contain: " << part;
}

TEST(Preflight, PaperCase1Theorem1) {
  const PreflightReport r = preflight(load_scenario_file(scenario_path("paper-case1")));
  EXPECT_TRUE(r.ok());
  EXPECT_EQ(r.count(Severity::Warning), 0) << format_report(r);
  EXPECT_TRUE(r.theorem1);
  EXPECT_FALSE(r.theorem2);
  expect_finding(r, check_code::kTheorem1, Severity::Info, "Theorem 1 applies");
  EXPECT_TRUE(contains(r.find(check_code::kTheorem1)->message, "root 5"));
  EXPECT_EQ(r.find(check_code::kTheorem2), nullptr);
  EXPECT_EQ(r.graph.roots, std::vector<int>{5});
  EXPECT_TRUE(r.graph.spanning_tree);
  EXPECT_FALSE(r.graph.strongly_connected);
  EXPECT_FALSE(r.graph.has_delays());
  EXPECT_DOUBLE_EQ(r.graph.max_degree, 2.0);
  ASSERT_TRUE(r.graph.gamma.has_value());
  EXPECT_NEAR((*r.graph.gamma)[4], 1.0, 1e-12);  // SPEC 2: gamma = e5
  ASSERT_EQ(r.graph.laplacian_eigenvalues.size(), 6u);
  EXPECT_NEAR(std::abs(r.graph.laplacian_eigenvalues[0]), 0.0, 1e-9);
  EXPECT_NEAR(r.graph.laplacian_eigenvalues[1].real(), 0.534, 1e-3);
  EXPECT_NEAR(r.graph.laplacian_eigenvalues[5].real(), 2.233, 1e-3);
  EXPECT_NEAR(std::abs(r.graph.laplacian_eigenvalues[5].imag()), 0.793, 1e-3);
  // SPEC 7 estimate: max(a lambda1/2 = 400, K/lambda_lo = 8/0.015) -> h_max = 5.22 ms.
  EXPECT_DOUBLE_EQ(r.step.observer_mode, 400.0);
  EXPECT_NEAR(r.step.controller_mode, 8.0 / 0.015, 1e-9);
  EXPECT_NEAR(r.step.h_max, 2.785 * 0.015 / 8.0, 1e-12);
  EXPECT_DOUBLE_EQ(r.max_c1_deviation, 0.0);
  EXPECT_DOUBLE_EQ(r.max_c2_ratio, 0.0);
  EXPECT_GT(r.min_parameter_margin, 0.0);
  EXPECT_TRUE(contains(format_report(r), "Verdict: OK,"));
}

TEST(Preflight, PaperCase2Theorem2) {
  for (const char* name : {"paper-case2-T0.02", "paper-case2-T1"}) {
    SCOPED_TRACE(name);
    const PreflightReport r = preflight(load_scenario_file(scenario_path(name)));
    EXPECT_TRUE(r.ok());
    EXPECT_EQ(r.count(Severity::Warning), 0) << format_report(r);
    EXPECT_FALSE(r.theorem1);
    EXPECT_TRUE(r.theorem2);
    expect_finding(r, check_code::kTheorem2, Severity::Info, "Theorem 2 applies");
    EXPECT_EQ(r.find(check_code::kTheorem1), nullptr);
    EXPECT_EQ(r.graph.roots, (std::vector<int>{1, 2, 3, 4, 5, 6}));
    EXPECT_TRUE(r.graph.strongly_connected);
    EXPECT_TRUE(r.graph.has_delays());
    ASSERT_TRUE(r.graph.gamma.has_value());
    EXPECT_NEAR((*r.graph.gamma)[0], 1.0 / 9.0, 1e-9);   // SPEC 2: 0.1111
    EXPECT_NEAR((*r.graph.gamma)[5], 1.0 / 18.0, 1e-9);  // 0.0556
    // K = 15: the controller mode 15/0.015 = 1000 1/s dominates; h = 1 ms < h_max/2.
    EXPECT_NEAR(r.step.fastest_mode, 1000.0, 1e-9);
    EXPECT_NEAR(r.step.h_max, 2.785e-3, 1e-12);
  }
  EXPECT_DOUBLE_EQ(preflight(load_scenario_file(scenario_path("paper-case2-T1"))).graph.max_delay,
                   1.0);
}

TEST(Preflight, RootsAreRobotIds) {
  std::string yaml = scenario_text("paper-case1");
  yaml = replace_once(yaml, "- id: 5", "- id: 50");
  yaml = replace_once(yaml, "\"5 -> 1\"", "\"50 -> 1\"");
  yaml = replace_once(yaml, "\"5 -> 4\"", "\"50 -> 4\"");
  const PreflightReport r = check(yaml);
  EXPECT_EQ(r.graph.roots, std::vector<int>{50});
  EXPECT_TRUE(r.theorem1);
}

TEST(Preflight, Case1GraphWithDelaysIsAnError) {
  const PreflightReport r =
      check(replace_once(scenario_text("paper-case1"), "  delay: 0.0\n", "  delay: 0.02\n"));
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(r.theorem1);
  EXPECT_FALSE(r.theorem2);
  expect_finding(r, check_code::kDelaysNotStronglyConnected, Severity::Error,
                 "delays up to 0.02 s on a graph that is not strongly connected: Theorem 2 needs "
                 "strong connectivity");
  EXPECT_EQ(r.find(check_code::kNoSpanningTree), nullptr);  // it has one
  EXPECT_TRUE(contains(format_report(r), "Verdict: ERRORS"));
}

TEST(Preflight, NoSpanningTreeIsAnError) {
  // Without robot 5's two out-edges, robot 5 is isolated and nobody reaches everyone.
  std::string yaml = scenario_text("paper-case1");
  yaml = replace_once(yaml, "    - \"5 -> 1\"\n", "");
  yaml = replace_once(yaml, "    - \"5 -> 4\"\n", "");
  const PreflightReport r = check(yaml);
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(r.graph.spanning_tree);
  EXPECT_TRUE(r.graph.roots.empty());
  EXPECT_FALSE(r.graph.gamma.has_value());
  EXPECT_FALSE(r.theorem1);
  expect_finding(r, check_code::kNoSpanningTree, Severity::Error, "the graph has no spanning tree");
  EXPECT_TRUE(contains(format_report(r), "none (no spanning tree)"));
}

TEST(Preflight, OneRobotIsAWarning) {
  // Robot 1 alone: no neighbour, no edge; it runs, but there is no consensus to test.
  std::string yaml = scenario_text("paper-case1");
  const auto robot2 = yaml.find("  - id: 2\n");
  const auto graph = yaml.find("graph:");
  ASSERT_TRUE(robot2 != std::string::npos && graph != std::string::npos);
  yaml.erase(robot2, graph - robot2);
  const auto edges = yaml.find("  edges:");
  const auto output = yaml.find("output:");
  ASSERT_TRUE(edges != std::string::npos && output != std::string::npos);
  yaml.replace(edges, output - edges, "  edges: []\n");
  const PreflightReport r = check(yaml);
  EXPECT_EQ(r.robots, 1);
  EXPECT_TRUE(r.ok()) << format_report(r);
  expect_finding(r, check_code::kSingleRobot, Severity::Warning, "no neighbour to agree with");
  // Two robots get no such warning.
  EXPECT_EQ(
      preflight(load_scenario_file(scenario_path("paper-case1"))).find(check_code::kSingleRobot),
      nullptr);
}

TEST(Preflight, StepAboveTheStabilityEstimateIsAnError) {
  // Case 2: h_max = 2.785 ms; h = 4 ms is what SPEC 7 found unstable in the transient.
  const PreflightReport r =
      check(replace_once(scenario_text("paper-case2-T0.02"), "step: 0.001", "step: 0.004"));
  EXPECT_FALSE(r.ok());
  expect_finding(r, check_code::kStepUnstable, Severity::Error,
                 "step h = 4 ms is above the RK4 limit h_max = 2.785/|lambda| = 2.785 ms");
  EXPECT_EQ(r.find(check_code::kStepMargin), nullptr);
}

TEST(Preflight, StepAboveHalfTheEstimateIsAWarning) {
  // Case 1: h_max = 5.22 ms, so 4 ms is stable by the estimate but has little margin.
  const PreflightReport r =
      check(replace_once(scenario_text("paper-case1"), "step: 0.001", "step: 0.004"));
  EXPECT_TRUE(r.ok());
  expect_finding(r, check_code::kStepMargin, Severity::Warning,
                 "step h = 4 ms is above h_max/2 = 2.611 ms");
  EXPECT_TRUE(contains(format_report(r), "Verdict: OK with warnings"));
}

/// A shipped scenario as a sampled-data controller at period `step`.
std::string sampled(const std::string& name, const std::string& step,
                    const std::string& control = "{mode: sampled}") {
  std::string text = replace_once(scenario_text(name), "step: 0.001", "step: " + step);
  return replace_once(text, "\ngravity: 0.0", "\ncontrol: " + control + "\ngravity: 0.0");
}

TEST(Preflight, SampledModeChecksTheHeldTorqueAgainstTheTrueArm) {
  // Robot 4 of case 2 (the lightest arm): K / lambda_min(H) = 15 / 0.0228 = 658.6 1/s; held
  // over 4 ms that is 2.63 (case 2 with T = 1 s diverges at 250 Hz), over 2 ms 1.32.
  const PreflightReport at250 = check(sampled("paper-case2-T1", "0.004"));
  expect_finding(at250, check_code::kHoldUnstable, Severity::Warning,
                 "robot 4: the torque held over T = 4 ms meets its fastest mode "
                 "K/lambda_min(H) = 658.6 1/s, product 2.634 >= 2");
  const PreflightReport at500 = check(sampled("paper-case2-T1", "0.002"));
  expect_finding(at500, check_code::kHoldMargin, Severity::Warning, "product 1.317 >= 1");
  EXPECT_EQ(at500.find(check_code::kHoldUnstable), nullptr);
  const PreflightReport at1k = check(sampled("paper-case2-T1", "0.001"));
  EXPECT_EQ(at1k.find(check_code::kHoldMargin), nullptr);
  EXPECT_EQ(at1k.find(check_code::kHoldUnstable), nullptr);
  // The continuous reference has no hold.
  EXPECT_EQ(check(scenario_text("paper-case2-T1")).find(check_code::kHoldMargin), nullptr);
}

TEST(Preflight, SampledModeIntegratesTheControllerInSubsteps) {
  // 4 ms is above case 2's RK4 limit of 2.785 ms; 4 substeps of 1 ms are not.
  expect_finding(check(sampled("paper-case2-T0.02", "0.004")), check_code::kStepUnstable,
                 Severity::Error,
                 "the controller's integration step (period / observer_substeps) 4 ms is above");
  const PreflightReport substeps =
      check(sampled("paper-case2-T0.02", "0.004", "{mode: sampled, observer_substeps: 4}"));
  EXPECT_EQ(substeps.find(check_code::kStepUnstable), nullptr);
  EXPECT_TRUE(substeps.ok());
}

TEST(Preflight, WithoutRetractionTheEigenFloorBoundsTheInertia) {
  // Only the floor epsilon_H = 0.005 bounds lambda_min(H_hat): 15/0.005 = 3000 1/s.
  const PreflightReport r = check(
      replace_once(scenario_text("paper-case2-T0.02"), "  enabled: true", "  enabled: false"));
  EXPECT_DOUBLE_EQ(r.step.inertia_bound, 0.005);
  EXPECT_NEAR(r.step.fastest_mode, 3000.0, 1e-9);
  // A worst case only (the floor is a last resort), so a warning rather than a refusal.
  expect_finding(r, check_code::kStepUnstable, Severity::Warning,
                 "h_max = 2.785/|lambda| = 0.9283 ms");
  EXPECT_TRUE(r.ok());
}

TEST(Preflight, C1ViolatedIsAWarning) {
  const PreflightReport r = check(replace_once(scenario_text("paper-case1"), "q0: [0.5, 0.8]\n",
                                               "q0: [0.5, 0.8]\n    xhat0: [0.6, 0.8]\n"));
  EXPECT_TRUE(r.ok());
  EXPECT_TRUE(r.theorem1);
  expect_finding(r, check_code::kC1, Severity::Warning,
                 "robot 5: (C1) violated: xhat0 != q0 (max |xhat0 - q0| = 0.1 rad)");
  EXPECT_EQ(r.find(check_code::kC1)->robot, 5);
  EXPECT_NEAR(r.max_c1_deviation, 0.1, 1e-12);
  EXPECT_TRUE(contains(format_report(r), "violated by robot 5"));
}

TEST(Preflight, C2ViolatedIsAWarning) {
  const PreflightReport r = check(replace_once(scenario_text("paper-case2-T1"), "q0: [0.5, 0.8]\n",
                                               "q0: [0.5, 0.8]\n    vhat0: [5.0, 0.0]\n"));
  EXPECT_TRUE(r.ok());
  expect_finding(
      r, check_code::kC2, Severity::Warning,
      "robot 5: (C2)/(C3) violated: max |vhat0 - v0| = 5 rad/s is not below lambda1 = 4");
  EXPECT_NEAR(r.max_c2_ratio, 1.25, 1e-12);
  // 3 rad/s (ratio 0.75) is inside the patch.
  const PreflightReport inside = check(replace_once(
      scenario_text("paper-case2-T1"), "q0: [0.5, 0.8]\n", "q0: [0.5, 0.8]\n    v0: [3.0, 0.0]\n"));
  EXPECT_EQ(inside.find(check_code::kC2), nullptr);
  EXPECT_NEAR(inside.max_c2_ratio, 0.75, 1e-12);
}

TEST(Preflight, ExactSignNeedsASmallStep) {
  const PreflightReport r =
      check(replace_once(scenario_text("paper-case1"), "sign: smooth", "sign: exact"));
  EXPECT_TRUE(r.ok());
  EXPECT_TRUE(r.step.exact_sign);
  EXPECT_DOUBLE_EQ(r.step.observer_mode, 0.0);
  expect_finding(r, check_code::kExactSignStep, Severity::Warning,
                 "the exact sign needs h <= 0.1 ms (SPEC 8.3), h = 1 ms");
}

TEST(Preflight, TrueParametersOutsidePropertyOneSetIsAWarning) {
  // lambda_min(H) of robot 4 is 0.0228 (SPEC 1): below a raised lambda_lo = 0.03.
  const PreflightReport r =
      check(replace_once(scenario_text("paper-case1"), "lambda_lo: 0.015", "lambda_lo: 0.03"));
  EXPECT_TRUE(r.ok());
  expect_finding(r, check_code::kParameters, Severity::Warning,
                 "robot 4: true parameters [0.724, 0.168, 0.084] are outside the Property-1 set P");
  EXPECT_EQ(r.find(check_code::kParameters)->robot, 4);
  EXPECT_EQ(r.count(Severity::Warning), 1) << format_report(r);
  EXPECT_LT(r.min_parameter_margin, 0.0);
}

}  // namespace
}  // namespace consensus
