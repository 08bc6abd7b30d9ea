// Tests of the scenario loader: the shipped paper scenarios carry SPEC's numbers (sections 2, 4,
// 5), and every kind of invalid scenario is refused with the field, the line of the offending
// node and a message "file:line:column: field: problem".
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <regex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "consensus/plant/planar_arm.hpp"
#include "consensus/scenario/scenario.hpp"

using consensus::method::ControllerGains;
using consensus::method::InEdge;
using consensus::method::RobotSetup;
using consensus::method::SignFunction;
using consensus::method::UpdateLaw;
using consensus::scenario::EdgeSpec;
using consensus::scenario::load_scenario_file;
using consensus::scenario::load_scenario_string;
using consensus::scenario::resolve_robot;
using consensus::scenario::resolve_robots;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;
using consensus::scenario::scenario_hash;
using consensus::scenario::ScenarioError;

namespace consensus {
namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string shipped(const std::string& name) {
  return std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/" + name + ".yaml";
}

// ---------------------------------------------------------------------------------------------
// Shipped scenarios

struct Edge {
  int from, to;
};

void expect_edges(const Scenario& s, const std::vector<Edge>& expected, std::int64_t delay_steps,
                  double delay) {
  ASSERT_EQ(s.edges.size(), expected.size());
  for (std::size_t e = 0; e < expected.size(); ++e) {
    SCOPED_TRACE("edge " + std::to_string(e));
    EXPECT_EQ(s.edges[e].from, expected[e].from);
    EXPECT_EQ(s.edges[e].to, expected[e].to);
    EXPECT_EQ(s.edges[e].weight, 1.0);
    EXPECT_EQ(s.edges[e].delay, delay);
    EXPECT_EQ(s.edges[e].delay_steps, delay_steps);
  }
}

// In-degrees d_i of SPEC 2, robot ids 1..6.
void expect_in_degrees(const Scenario& s, const std::vector<int>& d) {
  for (int id = 1; id <= 6; ++id)
    EXPECT_EQ(int(s.in_edges(id).size()), d[std::size_t(id - 1)]) << "robot " << id;
}

// Everything SPEC 1, 4 and 5 fix identically for all three paper scenarios.
void expect_paper_robots_and_numerics(const Scenario& s, double alpha, double K) {
  EXPECT_EQ(s.step, 0.001);
  EXPECT_EQ(s.gravity, 0.0);
  EXPECT_EQ(s.output.every, 10);
  EXPECT_EQ(s.output.convergence_tolerance, 1e-6);
  EXPECT_TRUE(s.hosts.empty());

  EXPECT_TRUE(s.retraction.enabled);
  EXPECT_EQ(s.retraction.center, Eigen::Vector3d(1.0, 0.25, 0.15));
  EXPECT_EQ(s.retraction.lambda_lo, 0.015);
  EXPECT_EQ(s.retraction.lambda_hi, 6.0);
  EXPECT_EQ(s.retraction.bisection_iterations, 30);

  // SPEC 1: masses, lengths, and the a1..a3 of its table (4 decimals).
  struct Row {
    double m1, m2, l1, l2, a1, a2, a3;
    double q1, q2;  // SPEC 4 main IC
  };
  const std::vector<Row> rows = {
      {1.0, 0.8, 1.0, 0.8, 1.3040, 0.3200, 0.1707, 0.9, -0.5},
      {1.2, 1.0, 0.9, 0.7, 1.2973, 0.3150, 0.1633, -0.6, 0.9},
      {1.5, 0.9, 1.1, 0.9, 1.9370, 0.4455, 0.2430, 0.3, 1.4},
      {0.9, 0.7, 0.8, 0.6, 0.7240, 0.1680, 0.0840, -1.0, -0.6},
      {1.3, 1.1, 1.2, 1.0, 2.5747, 0.6600, 0.3667, 0.5, 0.8},
      {1.1, 0.6, 1.0, 0.7, 1.0647, 0.2100, 0.0980, -0.3, -1.1},
  };
  ASSERT_EQ(s.robots.size(), 6u);
  for (std::size_t r = 0; r < rows.size(); ++r) {
    SCOPED_TRACE("robot " + std::to_string(r + 1));
    const RobotSpec& robot = s.robots[r];
    const Row& row = rows[r];
    EXPECT_EQ(robot.id, int(r) + 1);
    EXPECT_EQ(s.robot_index(robot.id), int(r));
    EXPECT_EQ(robot.host, "");
    ASSERT_EQ(robot.dof(), 2);
    EXPECT_EQ(robot.links[0].mass, row.m1);
    EXPECT_EQ(robot.links[1].mass, row.m2);
    EXPECT_EQ(robot.links[0].length, row.l1);
    EXPECT_EQ(robot.links[1].length, row.l2);
    for (const plant::LinkParameters& link : robot.links) {  // uniform rods
      EXPECT_DOUBLE_EQ(link.com, link.length / 2);
      EXPECT_DOUBLE_EQ(link.inertia, link.mass * link.length * link.length / 12);
    }
    const Eigen::VectorXd a = resolve_robot(s, robot.id).true_parameters;
    ASSERT_EQ(a.size(), 3);
    EXPECT_NEAR(a[0], row.a1, 5e-5);
    EXPECT_NEAR(a[1], row.a2, 5e-5);
    EXPECT_NEAR(a[2], row.a3, 5e-5);

    EXPECT_EQ(robot.q0, Eigen::Vector2d(row.q1, row.q2));
    EXPECT_EQ(robot.v0, Eigen::Vector2d::Zero());
    EXPECT_EQ(robot.xhat0, robot.q0);  // (C1)
    EXPECT_EQ(robot.vhat0, Eigen::Vector2d::Zero());
    EXPECT_EQ(robot.ahat0, Eigen::Vector3d(1.0, 0.25, 0.15));

    const ControllerGains& g = robot.gains;
    EXPECT_EQ(g.alpha, alpha);
    EXPECT_EQ(g.K, Eigen::Vector2d::Constant(K));
    EXPECT_EQ(g.Gamma, Eigen::Vector3d::Constant(0.01));
    EXPECT_EQ(g.lambda1, 4.0);
    EXPECT_EQ(g.lambda2, 200.0);
    EXPECT_EQ(g.sign, SignFunction::Smooth);
    EXPECT_EQ(g.sign_slope, 200.0);
    EXPECT_EQ(g.update_law, UpdateLaw::SlidingCorrected);
    EXPECT_EQ(g.eigen_floor, 0.005);
  }
  EXPECT_THROW(s.robot_index(7), std::out_of_range);
}

TEST(ShippedScenario, Case1) {
  const std::string path = shipped("paper-case1");
  const Scenario s = load_scenario_file(path);
  EXPECT_EQ(s.name, "paper-case1");
  EXPECT_EQ(s.source_file, path);
  EXPECT_EQ(s.source_text, read_text(path));
  EXPECT_EQ(s.steps, 20000);
  EXPECT_EQ(s.horizon(), 20.0);
  EXPECT_EQ(s.output.checkpoints, (std::vector<double>{1, 2, 5, 10, 20}));
  expect_paper_robots_and_numerics(s, 3.0, 8.0);
  // SPEC 2 case 1 (receiver <- sender: 1<-5, 4<-5, 2<-1, 2<-6, 3<-2, 3<-4, 6<-3), by (to, from).
  expect_edges(s, {{5, 1}, {1, 2}, {6, 2}, {2, 3}, {4, 3}, {5, 4}, {3, 6}}, 0, 0.0);
  expect_in_degrees(s, {1, 2, 2, 1, 0, 1});
  EXPECT_TRUE(s.in_edges(5).empty());  // the only root
  const std::vector<EdgeSpec> into3 = s.in_edges(3);
  ASSERT_EQ(into3.size(), 2u);
  EXPECT_EQ(into3[0].from, 2);
  EXPECT_EQ(into3[1].from, 4);
}

// A robot resolved once carries its in-edges (ascending sender, weight, delay in steps), its
// model, true parameters and initial state, exactly as the scenario gives them.
TEST(ResolveRobot, CarriesWhatTheRobotRunsWith) {
  const Scenario s = load_scenario_file(shipped("paper-case2-T0.02"));
  const RobotSetup r1 = resolve_robot(s, 1);
  EXPECT_EQ(r1.id, 1);
  EXPECT_EQ(r1.dof(), 2);
  EXPECT_EQ(r1.num_parameters(), 3);
  EXPECT_EQ(r1.step, s.step);
  ASSERT_EQ(r1.in_edges.size(), 2u);
  EXPECT_EQ(r1.in_edges[0].from, 3);
  EXPECT_EQ(r1.in_edges[1].from, 6);
  for (const InEdge& e : r1.in_edges) {
    EXPECT_EQ(e.delay_steps, 20);
    EXPECT_EQ(e.weight, 1.0);
  }
  const RobotSpec& spec = s.robots[std::size_t(s.robot_index(1))];
  EXPECT_EQ(r1.q0, spec.q0);
  EXPECT_EQ(r1.ahat0, spec.ahat0);
  EXPECT_EQ(r1.gains.K, spec.gains.K);
  EXPECT_EQ(r1.true_parameters, plant::physical_parameters(r1.model, spec.links));
  EXPECT_EQ(r1.retraction.center, s.retraction.center);
  EXPECT_THROW(resolve_robot(s, 7), std::out_of_range);
  EXPECT_EQ(resolve_robots(s).size(), s.robots.size());
}

// The step count is bounded (1e8 by default, a typo otherwise), and --max-steps raises it.
TEST(StepLimit, HorizonOverTheLimitIsRefusedUnlessRaised) {
  std::string text = read_text(shipped("paper-case1"));
  const auto at = text.find("horizon: 20.0");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 13, "horizon: 200000.0");  // 2e8 steps of 1 ms
  const auto checkpoints = text.find("checkpoints: [");
  ASSERT_NE(checkpoints, std::string::npos);
  text.replace(checkpoints, text.find(']', checkpoints) - checkpoints + 1, "checkpoints: []");
  try {
    load_scenario_string(text, "long.yaml");
    FAIL() << "2e8 steps were accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.field(), "time.horizon");
    EXPECT_NE(e.problem().find("at most 100000000 steps are allowed"), std::string::npos)
        << e.what();
    EXPECT_NE(e.problem().find("--max-steps N raises the limit"), std::string::npos) << e.what();
  }
  EXPECT_EQ(load_scenario_string(text, "long.yaml", 300'000'000).steps, 200'000'000);
  EXPECT_THROW(load_scenario_string(text, "long.yaml", 0), ScenarioError);
}

TEST(ShippedScenario, Case2Delay002) {
  const Scenario s = load_scenario_file(shipped("paper-case2-T0.02"));
  EXPECT_EQ(s.name, "paper-case2-T0.02");
  EXPECT_EQ(s.steps, 20000);
  EXPECT_EQ(s.output.checkpoints, (std::vector<double>{1, 2, 5, 10, 20}));
  expect_paper_robots_and_numerics(s, 2.0, 15.0);
  // SPEC 2 case 2: ring 1->2->..->6->1 plus chords 3->1, 5->3, 2->6, sorted by (to, from).
  expect_edges(s, {{3, 1}, {6, 1}, {1, 2}, {2, 3}, {5, 3}, {3, 4}, {4, 5}, {2, 6}, {5, 6}}, 20,
               0.02);
  expect_in_degrees(s, {2, 1, 2, 1, 1, 2});
  const std::vector<EdgeSpec> into1 = s.in_edges(1);
  ASSERT_EQ(into1.size(), 2u);
  EXPECT_EQ(into1[0].from, 3);  // ascending sender, whatever the file order (6 -> 1 comes first)
  EXPECT_EQ(into1[1].from, 6);
}

TEST(ShippedScenario, Case2Delay1) {
  const Scenario s = load_scenario_file(shipped("paper-case2-T1"));
  EXPECT_EQ(s.name, "paper-case2-T1");
  EXPECT_EQ(s.steps, 40000);
  EXPECT_EQ(s.horizon(), 40.0);
  EXPECT_EQ(s.output.checkpoints, (std::vector<double>{1, 2, 5, 10, 20, 40}));
  expect_paper_robots_and_numerics(s, 2.0, 15.0);
  expect_edges(s, {{3, 1}, {6, 1}, {1, 2}, {2, 3}, {5, 3}, {3, 4}, {4, 5}, {2, 6}, {5, 6}}, 1000,
               1.0);
  const std::vector<EdgeSpec> into6 = s.in_edges(6);
  ASSERT_EQ(into6.size(), 2u);
  EXPECT_EQ(into6[0].from, 2);
  EXPECT_EQ(into6[1].from, 5);
}

TEST(ShippedScenario, HashDependsOnTheTextOnly) {
  const Scenario a = load_scenario_file(shipped("paper-case1"));
  const Scenario b = load_scenario_string(read_text(shipped("paper-case1")), "elsewhere.yaml");
  EXPECT_EQ(scenario_hash(a), scenario_hash(b));
  EXPECT_EQ(scenario_hash(a).size(), 16u);
  EXPECT_NE(scenario_hash(a), scenario_hash(load_scenario_file(shipped("paper-case2-T1"))));
}

// ---------------------------------------------------------------------------------------------
// Invalid scenarios: a small valid base, one change per case.

/// The base scenario as lines, so a case can change one line and the expected error line is
/// found in the text it produced (never hard-coded against a text that may shift).
class Yaml {
 public:
  Yaml()
      : lines_{
            "name: base",
            "time:",
            "  step: 0.001",
            "  horizon: 0.5",
            "controller:",
            "  alpha: 3.0",
            "  K: 8.0",
            "  Gamma: 0.01",
            "  lambda1: 4.0",
            "  lambda2: 200.0",
            "retraction:",
            "  center: [1.0, 0.25, 0.15]",
            "robots:",
            "  - id: 1",
            "    links:",
            "      - {mass: 1.0, length: 1.0}",
            "      - {mass: 0.8, length: 0.8}",
            "    q0: [0.9, -0.5]",
            "    ahat0: [1.0, 0.25, 0.15]",
            "  - id: 2",
            "    links:",
            "      - {mass: 1.2, length: 0.9}",
            "      - {mass: 1.0, length: 0.7}",
            "    q0: [-0.6, 0.9]",
            "    ahat0: [1.2, 0.3, 0.16]",
            "graph:",
            "  delay: 0.02",
            "  edges:",
            "    - \"1 -> 2\"",
            "    - \"2 -> 1\"",
            "output:",
            "  every: 10",
            "  checkpoints: [0.1, 0.5]",
        } {}

  /// Replaces the first line that contains `needle`.
  Yaml& replace(const std::string& needle, const std::string& line) {
    lines_[find(needle)] = line;
    return *this;
  }
  /// Inserts `lines` after the first line that contains `needle`.
  Yaml& insert_after(const std::string& needle, const std::vector<std::string>& lines) {
    const std::size_t at = find(needle) + 1;
    lines_.insert(lines_.begin() + std::ptrdiff_t(at), lines.begin(), lines.end());
    return *this;
  }
  Yaml& append(const std::vector<std::string>& lines) {
    lines_.insert(lines_.end(), lines.begin(), lines.end());
    return *this;
  }
  /// Removes the lines from the one containing `first` up to, not including, `until`.
  Yaml& erase(const std::string& first, const std::string& until) {
    const std::size_t a = find(first), b = find(until);
    lines_.erase(lines_.begin() + std::ptrdiff_t(a), lines_.begin() + std::ptrdiff_t(b));
    return *this;
  }
  /// Removes the first line that contains `needle`.
  Yaml& erase(const std::string& needle) {
    lines_.erase(lines_.begin() + std::ptrdiff_t(find(needle)));
    return *this;
  }

  /// 1-based line of the first line containing `needle`, 0 if none.
  int line_of(const std::string& needle) const {
    for (std::size_t i = 0; i < lines_.size(); ++i)
      if (lines_[i].find(needle) != std::string::npos) return int(i) + 1;
    return 0;
  }
  std::string text() const {
    std::string text;
    for (const std::string& line : lines_) text += line + "\n";
    return text;
  }

 private:
  std::size_t find(const std::string& needle) const {
    const int line = line_of(needle);
    if (line == 0) throw std::logic_error("test base has no line containing '" + needle + "'");
    return std::size_t(line - 1);
  }
  std::vector<std::string> lines_;
};

TEST(ScenarioBase, IsValid) {
  const Scenario s = load_scenario_string(Yaml().text());
  EXPECT_EQ(s.source_file, "<string>");
  EXPECT_EQ(s.steps, 500);
  ASSERT_EQ(s.robots.size(), 2u);
  EXPECT_EQ(s.edges.size(), 2u);
  EXPECT_EQ(s.edges[0].delay_steps, 20);
  EXPECT_EQ(s.output.checkpoints, (std::vector<double>{0.1, 0.5}));
}

TEST(ScenarioBase, HostsReachedBySsh) {
  Yaml y;
  y.append({"hosts:", "  - {name: lab1, address: 10.0.0.1}",
            "  - {name: lab2, address: 10.0.0.2, ssh: robots@lab2, prefix: /opt/consensus}"});
  const Scenario s = load_scenario_string(y.text());
  ASSERT_EQ(s.hosts.size(), 2u);
  EXPECT_EQ(s.hosts[0].ssh, "");
  EXPECT_EQ(s.hosts[0].prefix, "");
  EXPECT_EQ(s.hosts[1].ssh, "robots@lab2");
  EXPECT_EQ(s.hosts[1].prefix, "/opt/consensus");
}

struct InvalidCase {
  std::string name;
  std::function<void(Yaml&)> change;
  std::string field;
  std::string line_needle;  ///< text of the line the error must point at, in the changed base
  std::string message;      ///< a distinctive part of problem()
};

std::ostream& operator<<(std::ostream& os, const InvalidCase& c) { return os << c.name; }

const std::vector<std::string> kHosts = {"hosts:", "  - {name: lab1, address: 10.0.0.1}"};

std::vector<InvalidCase> invalid_cases() {
  return {
      {"UnknownTopLevelKey", [](Yaml& y) { y.insert_after("name: base", {"colour: red"}); },
       "colour", "colour: red",
       "unknown key (allowed: clock_host, control, controller, description"},
      {"UnknownNestedKey", [](Yaml& y) { y.replace("step: 0.001", "  stepp: 0.001"); },
       "time.stepp", "stepp", "unknown key (allowed: horizon, step)"},
      {"UnknownLinkKey",
       [](Yaml& y) {
         y.replace("{mass: 1.0, length: 1.0}", "      - {mass: 1.0, length: 1.0, colour: 2}");
       },
       "robots[0].links[0].colour", "colour: 2", "unknown key"},
      {"StringForNumber", [](Yaml& y) { y.replace("horizon:", "  horizon: half"); }, "time.horizon",
       "horizon: half", "expected a number, got 'half'"},
      {"ListForNumber", [](Yaml& y) { y.replace("alpha:", "  alpha: [3.0]"); }, "controller.alpha",
       "alpha: [3.0]", "expected a number"},
      {"StringForIntegerId", [](Yaml& y) { y.replace("- id: 2", "  - id: two"); }, "robots[1].id",
       "id: two", "expected an integer"},
      {"MissingLinkMass",
       [](Yaml& y) { y.replace("{mass: 1.0, length: 1.0}", "      - {length: 1.0}"); },
       "robots[0].links[0].mass", "{length: 1.0}", "missing (required)"},
      // A missing key is reported at the mapping that should hold it (its first key).
      {"MissingLambda2", [](Yaml& y) { y.erase("lambda2:"); }, "controller.lambda2", "alpha: 3.0",
       "missing (required)"},
      {"MissingTime", [](Yaml& y) { y.erase("time:", "controller:"); }, "time", "name: base",
       "missing (required)"},
      {"ZeroK", [](Yaml& y) { y.replace("K: 8.0", "  K: 0"); }, "controller.K", "K: 0",
       "must be positive, got 0"},
      {"NegativeGamma", [](Yaml& y) { y.replace("Gamma:", "  Gamma: -0.01"); }, "controller.Gamma",
       "Gamma: -0.01", "must not be negative, got -0.01"},
      {"ZeroLambda1", [](Yaml& y) { y.replace("lambda1:", "  lambda1: 0.0"); },
       "controller.lambda1", "lambda1: 0.0", "must be positive, got 0"},
      {"NegativePerRobotK",
       [](Yaml& y) { y.insert_after("- id: 2", {"    controller: {K: [8.0, -1.0]}"}); },
       "robots[1].controller.K", "controller: {K:", "must be positive, got -1"},
      {"NegativeMass",
       [](Yaml& y) { y.replace("{mass: 0.8, length: 0.8}", "      - {mass: -0.8, length: 0.8}"); },
       "robots[0].links[1].mass", "mass: -0.8", "must be positive, got -0.8"},
      // The delay is checked per edge, so the default graph.delay points at the first edge.
      {"DelayNotWholeSteps", [](Yaml& y) { y.replace("delay: 0.02", "  delay: 0.0215"); },
       "graph.edges[0].delay", "\"1 -> 2\"", "must be a whole number of steps: 0.0215 s is 21.5"},
      {"EdgeDelayNotWholeSteps",
       [](Yaml& y) { y.replace("\"2 -> 1\"", "    - {from: 2, to: 1, delay: 0.0005}"); },
       "graph.edges[1].delay", "delay: 0.0005", "must be a whole number of steps"},
      {"HorizonNotWholeSteps", [](Yaml& y) { y.replace("horizon:", "  horizon: 0.5005"); },
       "time.horizon", "horizon: 0.5005", "must be a whole number of steps"},
      {"EdgeToMissingRobot", [](Yaml& y) { y.replace("\"1 -> 2\"", "    - \"1 -> 7\""); },
       "graph.edges[0]", "1 -> 7", "robot 7 is not in robots"},
      {"SelfLoop", [](Yaml& y) { y.replace("\"2 -> 1\"", "    - \"2 -> 2\""); }, "graph.edges[1]",
       "2 -> 2", "self loop on robot 2"},
      {"DuplicateEdge", [](Yaml& y) { y.replace("\"2 -> 1\"", "    - {from: 1, to: 2}  # again"); },
       "graph.edges[1]", "# again", "duplicate edge 1 -> 2"},
      {"MalformedEdge", [](Yaml& y) { y.replace("\"2 -> 1\"", "    - \"2 => 1\""); },
       "graph.edges[1]", "2 => 1", "expected \"j -> i\""},
      {"DuplicateRobotId", [](Yaml& y) { y.replace("- id: 2", "  - id: 1  # again"); },
       "robots[1].id", "# again", "duplicate robot id 1 (also robots[0])"},
      {"RobotIdZero", [](Yaml& y) { y.replace("- id: 1", "  - id: 0"); }, "robots[0].id", "id: 0",
       "must be >= 1"},
      {"NaNMass",
       [](Yaml& y) { y.replace("{mass: 1.2, length: 0.9}", "      - {mass: .nan, length: 0.9}"); },
       "robots[1].links[0].mass", ".nan", "must be finite, got .nan"},
      {"InfinitePosition", [](Yaml& y) { y.replace("q0: [0.9", "    q0: [.inf, -0.5]"); },
       "robots[0].q0[0]", ".inf", "must be finite, got .inf"},
      {"NegativeInfiniteHorizon", [](Yaml& y) { y.replace("horizon:", "  horizon: -.inf"); },
       "time.horizon", "-.inf", "must be finite"},
      {"Q0Length", [](Yaml& y) { y.replace("q0: [0.9", "    q0: [0.9, -0.5, 0.1]"); },
       "robots[0].q0", "0.9, -0.5, 0.1", "has 3 values, expected 2 (one per joint)"},
      {"Ahat0Length", [](Yaml& y) { y.replace("ahat0: [1.2", "    ahat0: [1.2, 0.3]"); },
       "robots[1].ahat0", "[1.2, 0.3]", "has 2 values, expected 3 (n(n+1)/2 parameters)"},
      {"KListLength", [](Yaml& y) { y.replace("K: 8.0", "  K: [8.0, 8.0, 8.0]"); }, "controller.K",
       "K: [8.0", "has 3 values, expected 2 (one per joint) or a single number"},
      {"BadSignEnum", [](Yaml& y) { y.insert_after("lambda2:", {"  sign: fuzzy"}); },
       "controller.sign", "sign: fuzzy", "must be 'smooth' or 'exact', got 'fuzzy'"},
      {"BadUpdateLawEnum", [](Yaml& y) { y.insert_after("lambda2:", {"  update_law: s"}); },
       "controller.update_law", "update_law: s", "must be 's_bar' or 's_hat', got 's'"},
      {"CheckpointBeyondHorizon",
       [](Yaml& y) { y.replace("checkpoints:", "  checkpoints: [0.1, 0.6]"); },
       "output.checkpoints[1]", "checkpoints:", "0.6 s is outside [0, horizon = 0.5 s]"},
      {"CheckpointNotOnWrittenRow",
       [](Yaml& y) { y.replace("checkpoints:", "  checkpoints: [0.105, 0.5]"); },
       "output.checkpoints[0]", "checkpoints:", "is not on a written row (output.every = 10"},
      {"EveryZero", [](Yaml& y) { y.replace("every:", "  every: 0"); }, "output.every", "every: 0",
       "must be >= 1"},
      {"RobotHostNotInHosts",
       [](Yaml& y) { y.insert_after("- id: 1", {"    host: lab2"}).append(kHosts); },
       "robots[0].host", "host: lab2", "host 'lab2' is not in hosts"},
      {"RobotHostWithoutHosts", [](Yaml& y) { y.insert_after("- id: 2", {"    host: lab1"}); },
       "robots[1].host", "host: lab1", "host 'lab1' is not in hosts"},
      {"ClockHostNotInHosts", [](Yaml& y) { y.append(kHosts).append({"clock_host: lab3"}); },
       "clock_host", "clock_host: lab3", "host 'lab3' is not in hosts"},
      {"MulticastHostAddress",
       [](Yaml& y) {
         y.append({"hosts:", "  - {name: lab1, address: 239.255.0.1}"});
       },
       "hosts[0].address", "239.255.0.1", "multicast addresses are not allowed"},
      {"SharedHostAddress",
       [](Yaml& y) {
         y.append({"hosts:", "  - {name: lab1, address: 127.0.0.1}",
                   "  - {name: lab2, address: 127.0.0.1}  # again"});
       },
       "hosts[1].address", "# again", "127.0.0.1 is also the address of host 'lab1'"},
      {"MalformedHostAddress",
       [](Yaml& y) {
         y.append({"hosts:", "  - {name: lab1, address: 10.0.0.256}"});
       },
       "hosts[0].address", "10.0.0.256", "expected an IPv4 address"},
      // ssh and prefix reach ssh as single words: no option, no blank, no shell character.
      {"SshDestinationIsAnOption",
       [](Yaml& y) {
         y.append({"hosts:", "  - {name: lab1, address: 10.0.0.1, ssh: -oProxyCommand=x}"});
       },
       "hosts[0].ssh", "-oProxyCommand", "not starting with '-'"},
      {"SshDestinationWithBlank",
       [](Yaml& y) {
         y.append({"hosts:", "  - {name: lab1, address: 10.0.0.1, ssh: 'lab 1'}"});
       },
       "hosts[0].ssh", "'lab 1'", "expected an OpenSSH destination"},
      {"PrefixNotAbsolute",
       [](Yaml& y) {
         y.append({"hosts:", "  - {name: lab1, address: 10.0.0.1, ssh: lab1, prefix: opt/c}"});
       },
       "hosts[0].prefix", "opt/c", "expected an absolute path"},
      {"PrefixWithShellCharacter",
       [](Yaml& y) {
         y.append({"hosts:", "  - {name: lab1, address: 10.0.0.1, ssh: lab1, prefix: /a;b}"});
       },
       "hosts[0].prefix", "/a;b", "without blanks or shell characters"},
      {"PrefixWithoutSsh",
       [](Yaml& y) {
         y.append({"hosts:", "  - {name: lab1, address: 10.0.0.1, prefix: /opt}"});
       },
       "hosts[0].prefix", "prefix: /opt", "only a host reached by ssh has a prefix"},
      {"DuplicateHost",
       [](Yaml& y) { y.append(kHosts).append({"  - {name: lab1, address: 10.0.0.2}"}); },
       "hosts[1].name", "10.0.0.2", "duplicate host 'lab1'"},
      // a1 = 0.1 makes H(a, q2 = 0) indefinite: the center must be an interior point of P.
      {"RetractionCenterOutsideP",
       [](Yaml& y) { y.replace("center:", "  center: [0.1, 0.25, 0.15]"); }, "retraction.center",
       "center: [0.1", "is not inside the Property-1 set of robot 1"},
      {"RetractionCenterLength", [](Yaml& y) { y.replace("center:", "  center: [1.0, 0.25]"); },
       "retraction.center", "center: [1.0, 0.25]", "has 2 values, expected 3"},
      {"RetractionMissingCenter",
       [](Yaml& y) { y.insert_after("center:", {"  enabled: true"}).erase("center:"); },
       "retraction.center", "enabled: true", "missing (required)"},
      {"LambdaHiBelowLo",
       [](Yaml& y) {
         y.insert_after("center:", {"  lambda_lo: 0.5", "  lambda_hi: 0.4"});
       },
       "retraction.lambda_hi", "lambda_hi: 0.4", "must be above lambda_lo (0.5)"},
      {"AlphaPerRobot",
       [](Yaml& y) { y.insert_after("- id: 1", {"    controller: {alpha: 2.0}"}); },
       "robots[0].controller.alpha", "alpha: 2.0", "alpha is common to all robots"},
      {"EmptyRobotList",
       [](Yaml& y) { y.erase("- id: 1", "graph:").replace("robots:", "robots: []"); }, "robots",
       "robots: []", "expected a non-empty list of robots"},
      {"EmptyLinkList",
       [](Yaml& y) {
         y.erase("{mass: 1.0, length: 1.0}")
             .erase("{mass: 0.8, length: 0.8}")
             .replace("links:", "    links: []");
       },
       "robots[0].links", "links: []", "expected a non-empty list of links"},
      // Without the retraction (which needs one parameter count) robots may differ in dof, but
      // an edge between them cannot: their joint positions are not comparable.
      {"EdgeBetweenDifferentDof",
       [](Yaml& y) {
         y.replace("center:", "  enabled: false")
             .insert_after("{mass: 1.0, length: 0.7}", {"      - {mass: 0.5, length: 0.5}"})
             .replace("q0: [-0.6", "    q0: [-0.6, 0.9, 0.1]")
             .replace("ahat0: [1.2", "    ahat0: [1.2, 0.3, 0.16, 0.1, 0.1, 0.1]");
       },
       "graph.edges[0]", "\"1 -> 2\"",
       "robots 1 (2 joints) and 2 (3 joints) cannot agree on a joint position"},
      {"RetractionWithDifferentDof",
       [](Yaml& y) {
         y.insert_after("{mass: 1.0, length: 0.7}", {"      - {mass: 0.5, length: 0.5}"})
             .replace("q0: [-0.6", "    q0: [-0.6, 0.9, 0.1]")
             .replace("ahat0: [1.2", "    ahat0: [1.2, 0.3, 0.16, 0.1, 0.1, 0.1]");
       },
       "robots[1].links", "{mass: 1.2", "all robots need the same number of joints"},
      // Ids travel as int32 (idl/consensus.idl): a larger one must not wrap (2^32 + 6 -> 6).
      {"IdBeyond32Bits", [](Yaml& y) { y.replace("- id: 2", "  - id: 4294967302"); },
       "robots[1].id", "id: 4294967302",
       "must fit in 32 bits (at most 2147483647), got 4294967302"},
      {"CompactEdgeIdBeyond32Bits",
       [](Yaml& y) { y.replace("\"1 -> 2\"", "    - \"4294967297 -> 2\""); }, "graph.edges[0]",
       "4294967297 -> 2", "robot id 4294967297 is not in 1..2147483647"},
      {"EdgeFromBeyond32Bits",
       [](Yaml& y) { y.replace("\"1 -> 2\"", "    - {from: 4294967297, to: 2}"); },
       "graph.edges[0].from", "from: 4294967297", "must fit in 32 bits"},
      // At most 1e8 steps: a horizon of 1e12 s or a step of 1e-12 s is a typo, not a run.
      {"HorizonTooManySteps", [](Yaml& y) { y.replace("horizon:", "  horizon: 1e12"); },
       "time.horizon", "horizon: 1e12", "steps of 0.001 s; at most 100000000 steps"},
      {"StepTooSmall", [](Yaml& y) { y.replace("step: 0.001", "  step: 1e-12"); }, "time.horizon",
       "horizon: 0.5", "is 5e+11 steps of 1e-12 s; at most 100000000 steps"},
      {"YamlSyntaxError", [](Yaml& y) { y.replace("alpha:", "  alpha: 3.0: 4.0"); }, "",
       "alpha: 3.0: 4.0", "YAML syntax: "},
      {"YamlBadIndentation", [](Yaml& y) { y.replace("Gamma:", "   Gamma: 0.01"); }, "",
       "   Gamma: 0.01", "YAML syntax: "},
      {"YamlSequenceEntryAsValue", [](Yaml& y) { y.replace("K: 8.0", "  K: - 8.0"); }, "",
       "K: - 8.0", "YAML syntax: "},
  };
}

class InvalidScenario : public ::testing::TestWithParam<InvalidCase> {};

TEST_P(InvalidScenario, IsRefusedWithFieldLineAndProblem) {
  const InvalidCase& c = GetParam();
  Yaml yaml;
  c.change(yaml);
  const std::string text = yaml.text();
  const int line = yaml.line_of(c.line_needle);
  ASSERT_GT(line, 0) << "bad test case: no line contains '" << c.line_needle << "'";
  SCOPED_TRACE("scenario text:\n" + text);
  try {
    load_scenario_string(text, "case.yaml");
    FAIL() << "accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), "case.yaml");
    EXPECT_EQ(e.field(), c.field);
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(e.problem().find(c.message), std::string::npos) << e.what();
    // what() is "file:line:column: field: problem" (no "field: " when there is no field).
    const std::string prefix = "case.yaml:" + std::to_string(line) + ":";
    EXPECT_EQ(std::string(e.what()).rfind(prefix, 0), 0u) << e.what();
    const std::string tail = (c.field.empty() ? "" : c.field + ": ") + e.problem();
    const std::string what = e.what();
    ASSERT_GE(what.size(), tail.size());
    EXPECT_EQ(what.substr(what.size() - tail.size()), tail);
  }
}

INSTANTIATE_TEST_SUITE_P(Kinds, InvalidScenario, ::testing::ValuesIn(invalid_cases()),
                         [](const ::testing::TestParamInfo<InvalidCase>& info) {
                           return info.param.name;
                         });

TEST(InvalidScenarioFile, EmptyText) {
  try {
    load_scenario_string("# nothing here\n", "empty.yaml");
    FAIL() << "accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.line(), 1);
    EXPECT_EQ(e.field(), "");
    EXPECT_STREQ(e.what(), "empty.yaml:1:1: the file is empty");
  }
}

TEST(InvalidScenarioFile, MissingFile) {
  const std::string path = ::testing::TempDir() + "/no-such-dir/no-such-scenario.yaml";
  try {
    load_scenario_file(path);
    FAIL() << "accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), 0);
    EXPECT_EQ(e.field(), "");
    EXPECT_EQ(std::string(e.what()), path + ": cannot open the file");
  }
}

// A path that is not a readable regular file gets its own message, not "the file is empty".
TEST(InvalidScenarioFile, Directory) {
  const std::string path = ::testing::TempDir();
  try {
    load_scenario_file(path);
    FAIL() << "accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": is a directory, not a scenario file");
  }
}

TEST(InvalidScenarioFile, Fifo) {
  const std::string path =
      ::testing::TempDir() + "/test_scenario_fifo-" + std::to_string(::getpid()) + ".yaml";
  ::unlink(path.c_str());
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0) << std::strerror(errno);
  try {
    load_scenario_file(path);  // must not block on the FIFO
    ADD_FAILURE() << "accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(std::string(e.what()),
              path + ": is not a regular file (a FIFO); give a scenario YAML file");
  }
  ::unlink(path.c_str());
}

TEST(InvalidScenarioFile, Unreadable) {
  if (::geteuid() == 0) GTEST_SKIP() << "root reads any file";
  const std::string path =
      ::testing::TempDir() + "/test_scenario_unreadable-" + std::to_string(::getpid()) + ".yaml";
  {
    std::ofstream out(path, std::ios::binary);
    out << Yaml().text();
  }
  ::chmod(path.c_str(), 0);
  try {
    load_scenario_file(path);
    ADD_FAILURE() << "accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": cannot read the file: Permission denied");
  }
  ::unlink(path.c_str());
}

// The full message of a file with an error, column included: "file:line:column: field: problem".
TEST(InvalidScenarioFile, MessageFormatNamesFileLineColumnField) {
  const std::string path =
      ::testing::TempDir() + "/test_scenario_bad_K-" + std::to_string(::getpid()) + ".yaml";
  Yaml yaml;
  yaml.replace("K: 8.0", "  K: -2.5");
  {
    std::ofstream out(path, std::ios::binary);
    out << yaml.text();
  }
  try {
    load_scenario_file(path);
    FAIL() << "accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.problem(), "must be positive, got -2.5");
    // "  K: -2.5": the value starts at column 6.
    EXPECT_EQ(std::string(e.what()), path + ":7:6: controller.K: must be positive, got -2.5");
    const std::regex format(R"(^(.+):(\d+):(\d+): ([A-Za-z_.\[\]0-9]+): (.+)$)");
    std::smatch m;
    const std::string what = e.what();
    ASSERT_TRUE(std::regex_match(what, m, format)) << what;
    EXPECT_EQ(m[1], path);
    EXPECT_EQ(std::stoi(m[2]), e.line());
    EXPECT_EQ(m[4], e.field());
    EXPECT_EQ(m[5], e.problem());
  }
  std::remove(path.c_str());
}

}  // namespace
}  // namespace consensus
