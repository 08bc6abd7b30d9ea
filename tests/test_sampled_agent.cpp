// Sampled-data control (Agent with a RobotInterface): determinism, the MuJoCo backend against
// the analytic one on a paper scenario, how a failing robot is reported, and the scenario keys.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "consensus/method/agent.hpp"
#include "consensus/method/robot_backends.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/scenario/scenario.hpp"
#include "consensus/sim/simulator.hpp"

using consensus::method::Agent;
using consensus::method::AgentRecord;
using consensus::method::ControlMode;
using consensus::method::make_simulated_robot;
using consensus::method::RobotFailure;
using consensus::method::RobotSetup;
using consensus::method::Sample;
using consensus::run::robot_csv_name;
using consensus::run::RunSummary;
using consensus::run::summarize_run;
using consensus::scenario::load_scenario_string;
using consensus::scenario::resolve_robot;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;
using consensus::scenario::ScenarioError;
using consensus::sim::simulate;

namespace consensus {
namespace {

namespace fs = std::filesystem;

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// A paper scenario in sampled mode with `backend`, a shorter horizon and control period.
std::string sampled(const std::string& name, const std::string& backend, const std::string& horizon,
                    const std::string& step = "0.001") {
  std::string text =
      read_text(std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/" + name + ".yaml");
  text = std::regex_replace(text, std::regex(R"(horizon: [0-9.]+)"), "horizon: " + horizon);
  text = std::regex_replace(text, std::regex(R"(checkpoints: \[[^\]]*\])"),
                            "checkpoints: [" + horizon + "]");
  text = std::regex_replace(text, std::regex(R"(  step: [0-9.]+)"), "  step: " + step);
  text = std::regex_replace(
      text, std::regex(R"(\ngravity: ([0-9.]+))"),
      "\ngravity: $1\ncontrol: {mode: sampled}\nhardware: {backend: " + backend + "}");
  return text;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) /
                       ("consensus_test_sampled-" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(SampledAgent, SameScenarioSameBits) {
  const Scenario s = load_scenario_string(sampled("paper-case1", "analytic", "1.0"), "case1");
  const fs::path a = fresh_dir("a"), b = fresh_dir("b");
  ASSERT_EQ(simulate(s, a.string()).failure, "");
  ASSERT_EQ(simulate(s, b.string()).failure, "");
  for (const RobotSpec& robot : s.robots) {
    const std::string csv = robot_csv_name(robot.id);
    EXPECT_EQ(read_text(a / csv), read_text(b / csv)) << csv;
  }
}

/// The largest |q_mujoco - q_analytic| over every row and robot of the two runs.
double largest_position_difference(const fs::path& x, const fs::path& y, const Scenario& s) {
  double worst = 0.0;
  for (const RobotSpec& robot : s.robots) {
    std::istringstream a(read_text(x / robot_csv_name(robot.id)));
    std::istringstream b(read_text(y / robot_csv_name(robot.id)));
    std::string la, lb;
    std::getline(a, la);
    std::getline(b, lb);  // headers
    while (std::getline(a, la) && std::getline(b, lb)) {
      std::istringstream fa(la), fb(lb);
      std::string va, vb;
      for (int column = 0; column <= robot.dof(); ++column) {  // t, q1..qn
        std::getline(fa, va, ',');
        std::getline(fb, vb, ',');
        if (column > 0) worst = std::max(worst, std::abs(std::stod(va) - std::stod(vb)));
      }
    }
  }
  return worst;
}

// Both backends integrate the arm with RK4 at the same physics step, so they agree to rounding;
// measured over 1 s of case 2 (T = 0.02 s): 5.3e-16 rad. The bound leaves room for other
// toolchains and MuJoCo builds.
/// In-process network of sampled agents stepping together. Sample k of robot j reaches robot
/// i before cycle arrival(j, i, k) (>= k; k: in time for everything) in stream order. Returns
/// every record as text; adds the late samples counted to *late.
template <class Arrival>
std::string run_network(const Scenario& s, bool hold_late, Arrival arrival,
                        std::int64_t* late = nullptr) {
  std::vector<Agent> agents;
  for (const RobotSpec& spec : s.robots) {
    const RobotSetup setup = resolve_robot(s, spec.id);
    agents.emplace_back(setup, make_simulated_robot(setup));
    if (hold_late) agents.back().hold_late_samples();
  }
  struct InFlight {
    std::int64_t due;
    std::size_t to;
    Sample sample;
  };
  std::vector<InFlight> flight;  // in send order, so each stream stays in order
  std::ostringstream text;
  text.precision(17);
  for (std::int64_t k = 0; k < s.steps; ++k) {
    for (Agent& a : agents)
      for (std::size_t r = 0; r < agents.size(); ++r)
        for (int from : agents[r].in_neighbours())
          if (from == a.id()) flight.push_back({arrival(from, agents[r].id(), k), r, a.sample()});
    std::vector<InFlight> later;
    std::vector<bool> blocked(agents.size() * 64, false);  // (receiver, sender) stream held up
    for (InFlight& f : flight) {
      const std::size_t stream = f.to * 64 + std::size_t(f.sample.robot);
      if (f.due > k || blocked[stream]) {
        blocked[stream] = true;
        later.push_back(std::move(f));
      } else {
        agents[f.to].receive(f.sample);
      }
    }
    flight.swap(later);
    for (Agent& a : agents) {
      const AgentRecord& rec = a.step();
      text << a.id() << ' ' << rec.step << ' ' << rec.q.transpose() << ' ' << rec.tau.transpose()
           << '\n';
    }
  }
  if (late)
    for (const Agent& a : agents)
      for (std::int64_t n : a.late_samples()) *late += n;
  return text.str();
}

// The real-time rule changes nothing while every sample is in time: the same bits as
// lockstep, even when samples come well after they were sent but within their delay (20
// steps here). A stream that stalls beyond its delay gives late samples, counted, and
// another result.
TEST(SampledAgent, HeldLateSamplesAreLockstepWhileEverySampleIsInTime) {
  const Scenario s = load_scenario_string(sampled("paper-case2-T0.02", "analytic", "0.3"), "case2");
  std::int64_t late = 0;
  const std::string lockstep = run_network(s, false, [](int, int, std::int64_t k) { return k; });
  EXPECT_EQ(run_network(
                s, true, [](int, int, std::int64_t k) { return k; }, &late),
            lockstep);
  EXPECT_EQ(late, 0);
  late = 0;
  // Sample 0 is sent before the start (the initial history); sample k is needed at k + 20.
  auto within_delay = [](int, int, std::int64_t k) { return k == 0 ? k : k + 20; };
  EXPECT_EQ(run_network(s, true, within_delay, &late), lockstep);
  EXPECT_EQ(late, 0);
  // Robot 2 -> 3 stalls: samples 100..129 all arrive before cycle 130. Cycles 120..129 read
  // samples 100..109 and find only 99: 10 late samples.
  auto stall = [](int from, int to, std::int64_t k) {
    return from == 2 && to == 3 && k >= 100 && k < 130 ? std::int64_t(130) : k;
  };
  late = 0;
  EXPECT_NE(run_network(s, true, stall, &late), lockstep);
  EXPECT_EQ(late, 10);
}

TEST(SampledAgent, ContinuousAgentsCannotHoldLateSamples) {
  const Scenario s = load_scenario_string(
      read_text(std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/paper-case1.yaml"), "case1");
  Agent agent(resolve_robot(s, 1));
  EXPECT_THROW(agent.hold_late_samples(), std::logic_error);
}

TEST(SampledAgent, MujocoAgreesWithTheAnalyticModelOverOneSecond) {
  const Scenario analytic =
      load_scenario_string(sampled("paper-case2-T0.02", "analytic", "1.0"), "analytic");
  const Scenario mujoco =
      load_scenario_string(sampled("paper-case2-T0.02", "mujoco", "1.0"), "mujoco");
  const fs::path a = fresh_dir("analytic"), m = fresh_dir("mujoco");
  ASSERT_EQ(simulate(analytic, a.string()).failure, "");
  ASSERT_EQ(simulate(mujoco, m.string()).failure, "");
  EXPECT_LT(largest_position_difference(a, m, analytic), 1e-9);
}

TEST(SampledAgent, ConvergesAtTwoKilohertzLikeTheContinuousReference) {
  const Scenario s =
      load_scenario_string(sampled("paper-case2-T0.02", "analytic", "10.0", "0.0005"), "2k");
  const fs::path dir = fresh_dir("2k");
  ASSERT_EQ(simulate(s, dir.string()).failure, "");
  const RunSummary summary = summarize_run(dir.string(), s, "");
  // The continuous reference is at 3.98e-9 at 10 s (docs/reproduction.md).
  EXPECT_LT(summary.final_spread, 1e-6);
}

/// A robot that answers the first reads and then falls silent. Its deactivation is recorded in
/// a flag the test owns: the agent destroys the robot, so the flag must outlive it.
class SilentAfter final : public plant::RobotInterface {
 public:
  SilentAfter(int dof, int good_writes, bool& deactivated)
      : deactivated(deactivated), dof_(dof), good_writes_(good_writes) {}
  int dof() const override { return dof_; }
  const char* backend() const override { return "test"; }
  plant::RobotStatus configure(double) override { return {}; }
  plant::RobotStatus activate() override { return {}; }
  plant::RobotStatus deactivate() override {
    deactivated = true;
    return {};
  }
  plant::RobotStatus read(plant::JointMeasurement& m) noexcept override {
    m.sequence = step_;
    m.stamp = 0.0;
    m.q = Eigen::VectorXd::Constant(dof_, 0.1);
    m.v = Eigen::VectorXd::Zero(dof_);
    return {};
  }
  plant::RobotStatus write(const Eigen::Ref<const Eigen::VectorXd>&) noexcept override {
    if (step_ >= good_writes_)
      return plant::RobotStatus::failure(plant::RobotStatusCode::Timeout, "sent no state for 5 s");
    ++step_;
    return {};
  }
  bool& deactivated;

 private:
  int dof_, good_writes_;
  std::int64_t step_ = 0;
};

TEST(SampledAgent, ASilentRobotFailsTheStepWithItsName) {
  const Scenario s = load_scenario_string(sampled("paper-case1", "analytic", "1.0"), "case1");
  bool deactivated = false;
  {
    Agent agent(resolve_robot(s, 5), std::make_unique<SilentAfter>(2, 3, deactivated));
    // robot 5 has no in-neighbours
    for (int k = 0; k < 3; ++k) agent.step();
    try {
      agent.step();
      FAIL() << "the fourth step should fail";
    } catch (const RobotFailure& e) {
      EXPECT_EQ(std::string(e.what()), "robot 5 (test): sent no state for 5 s");
    }
    EXPECT_FALSE(deactivated);
  }
  EXPECT_TRUE(deactivated);  // the agent leaves the arm at zero torque
}

void expect_error(const std::string& yaml, const std::string& fragment) {
  try {
    load_scenario_string(yaml, "s.yaml");
    ADD_FAILURE() << "accepted; expected an error with: " << fragment;
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(SampledScenario, KeysAreReadAndChecked) {
  const std::string base = sampled("paper-case1", "mujoco", "1.0");
  const Scenario s = load_scenario_string(base, "s.yaml");
  EXPECT_EQ(s.control.mode, ControlMode::Sampled);
  EXPECT_EQ(resolve_robot(s, 1).hardware.backend, plant::PlantBackend::Mujoco);

  // A backend that drives by samples needs sampled mode.
  expect_error(std::regex_replace(base, std::regex("control: \\{mode: sampled\\}"), ""),
               "hardware.backend: backend 'mujoco' drives a robot by samples");
  // The robot side's keys need a link.
  expect_error(std::regex_replace(base, std::regex("backend: mujoco"),
                                  "backend: analytic, torque_limit: 10"),
               "need backend: link");
  expect_error(std::regex_replace(base, std::regex("backend: mujoco"), "backend: lnk"),
               "hardware.backend: must be 'analytic', 'mujoco' or 'link', got 'lnk'");
  expect_error(std::regex_replace(base, std::regex("control: \\{mode: sampled\\}"),
                                  "control: {mode: sampled, observer_substeps: 0}"),
               "control.observer_substeps: must be >= 1");
  // Addresses are one robot's, and must be IPv4:port.
  expect_error(std::regex_replace(base, std::regex("backend: mujoco"),
                                  "backend: link, address: 127.0.0.1:7000"),
               "hardware.address: an address belongs to one robot's hardware");
  expect_error(std::regex_replace(base, std::regex("    ahat0: \\[1.0, 0.25, 0.15\\]\n"),
                                  "    ahat0: [1.0, 0.25, 0.15]\n    hardware: {backend: link, "
                                  "address: localhost}\n",
                                  std::regex_constants::format_first_only),
               "robots[0].hardware.address: expected IPv4:port");
  // A driver started by hand needs the key file it was started with, and only it has one.
  auto robot_hardware = [&](const std::string& hardware) {
    return std::regex_replace(base, std::regex("    ahat0: \\[1.0, 0.25, 0.15\\]\n"),
                              "    ahat0: [1.0, 0.25, 0.15]\n    hardware: {" + hardware + "}\n",
                              std::regex_constants::format_first_only);
  };
  expect_error(robot_hardware("backend: link, address: \"127.0.0.1:7000\""),
               "robots[0].hardware.key_file: a driver at address 127.0.0.1:7000 needs the link "
               "key file it was started with");
  expect_error(robot_hardware("backend: link, key_file: robot1.key"),
               "robots[0].hardware.key_file: a key file is for a driver at an address");
  expect_error(std::regex_replace(base, std::regex("backend: mujoco"),
                                  "backend: link, key_file: robot1.key"),
               "hardware.key_file: a link key belongs to one robot's hardware");
  const Scenario by_hand = load_scenario_string(
      robot_hardware("backend: link, address: \"127.0.0.1:7000\", key_file: robot1.key"), "s.yaml");
  EXPECT_EQ(resolve_robot(by_hand, 1).hardware.key_file, "robot1.key");
}

TEST(SampledScenario, TheSimulatorRefusesALinkRobotByName) {
  const Scenario s = load_scenario_string(sampled("paper-case1", "link", "1.0"), "s.yaml");
  try {
    simulate(s, fresh_dir("link").string());
    FAIL() << "a link robot cannot run in-process";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("robot 1: a link robot is reached through "
                                         "consensus-robot"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace consensus
