// Two agents stepped as a pair (method/agent_pair.hpp) must be exactly the two agents stepped
// alone: the same records, states, metrics and usage, bit for bit, at every step; and when a
// run fails, the same failure at the same robot and step with the same figures kept. Runs the
// shipped case 2 with per-robot gains that differ within each pair (sign function, update law,
// a floor active at most stages), the same in a vertical plane (five parameters), the shipped
// network models, and steps too long for RK4, which diverge.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/method/agent_pair.hpp"
#include "consensus/method/robot_backends.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::method {
namespace {

std::string shipped_text(const std::string& name) {
  std::ifstream in(std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/" + name + ".yaml");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// `text` with every `from` replaced by `to`; the test fails if there is none.
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  for (; at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
  return text;
}

bool same_bits(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * std::size_t(a.size())) == 0;
}

// A scenario's agents wired as the in-process simulator wires them, stepped either each alone
// or in neighbouring pairs where AgentPair::can_pair allows.
class Network {
 public:
  Network(const scenario::Scenario& scenario, bool pairs) {
    for (const RobotSetup& robot : scenario::resolve_robots(scenario))
      agents_.push_back(std::make_unique<Agent>(robot));
    receivers_.resize(agents_.size());
    for (const scenario::EdgeSpec& edge : scenario.edges)
      receivers_[std::size_t(scenario.robot_index(edge.from))].push_back(
          std::size_t(scenario.robot_index(edge.to)));
    pair_of_.resize(agents_.size());
    for (std::size_t i = 0; pairs && i + 1 < agents_.size(); ++i)
      if (AgentPair::can_pair(*agents_[i], *agents_[i + 1])) {
        pair_of_[i] = std::make_unique<AgentPair>(*agents_[i], *agents_[i + 1]);
        ++i;
        ++pairs_;
      }
    publish();
  }
  int pairs() const { return pairs_; }
  std::size_t size() const { return agents_.size(); }
  const Agent& agent(std::size_t i) const { return *agents_[i]; }

  // One lockstep step; the records in robot order. Rethrows what a step throws, with the
  // records taken before it.
  void step(std::vector<AgentRecord>& records) {
    records.clear();
    for (std::size_t i = 0; i < agents_.size(); ++i) {
      if (AgentPair* pair = pair_of_[i].get()) {
        pair->compute();
        records.push_back(pair->take_step(0));
        records.push_back(pair->take_step(1));
        ++i;
      } else {
        records.push_back(agents_[i]->step());
      }
    }
    publish();
  }

 private:
  void publish() {
    for (std::size_t i = 0; i < agents_.size(); ++i) {
      agents_[i]->state_sample_into(sample_);
      for (std::size_t r : receivers_[i]) agents_[r]->receive(sample_);
    }
  }
  std::vector<std::unique_ptr<Agent>> agents_;
  std::vector<std::vector<std::size_t>> receivers_;
  std::vector<std::unique_ptr<AgentPair>> pair_of_;
  int pairs_ = 0;
  Sample sample_;
};

::testing::AssertionResult SameRecord(const AgentRecord& alone, const AgentRecord& paired) {
  if (alone.step != paired.step || std::memcmp(&alone.t, &paired.t, sizeof alone.t) != 0)
    return ::testing::AssertionFailure() << "step " << alone.step << " vs " << paired.step;
  const std::pair<const char*, std::pair<const Eigen::VectorXd*, const Eigen::VectorXd*>> fields[] =
      {{"q", {&alone.q, &paired.q}},
       {"qdot", {&alone.qdot, &paired.qdot}},
       {"vhat", {&alone.vhat, &paired.vhat}},
       {"tau", {&alone.tau, &paired.tau}},
       {"ahat", {&alone.ahat, &paired.ahat}}};
  for (const auto& [name, values] : fields)
    if (!same_bits(*values.first, *values.second))
      return ::testing::AssertionFailure()
             << name << " differs at step " << alone.step << ": " << values.first->transpose()
             << " alone, " << values.second->transpose() << " paired";
  return ::testing::AssertionSuccess();
}

void expect_same_figures(const Agent& alone, const Agent& paired) {
  SCOPED_TRACE("robot " + std::to_string(alone.id()));
  EXPECT_EQ(alone.step_index(), paired.step_index());
  const AgentMetrics &a = alone.metrics(), &b = paired.metrics();
  EXPECT_EQ(std::memcmp(&a.peak_torque, &b.peak_torque, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&a.patch_ratio, &b.patch_ratio, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&a.final_velocity, &b.final_velocity, sizeof(double)), 0);
  EXPECT_EQ(a.retractions, b.retractions);
  EXPECT_EQ(a.floor_activations, b.floor_activations);
  const std::vector<EdgeUsage> ua = alone.edge_usage(), ub = paired.edge_usage();
  ASSERT_EQ(ua.size(), ub.size());
  for (std::size_t j = 0; j < ua.size(); ++j) {
    EXPECT_EQ(ua[j].steps, ub[j].steps);
    EXPECT_EQ(ua[j].samples, ub[j].samples);
    EXPECT_EQ(ua[j].lost, ub[j].lost);
    EXPECT_EQ(ua[j].age_max, ub[j].age_max);
  }
  Sample sa, sb;
  alone.state_sample_into(sa);
  paired.state_sample_into(sb);
  EXPECT_TRUE(same_bits(sa.q, sb.q) && same_bits(sa.vhat, sb.vhat));
}

// Steps both networks `steps` times (or until a step throws) comparing every record; returns
// the failure's message, if any, after checking that both failed alike.
std::optional<std::string> expect_pairs_step_as_alone(const std::string& yaml, std::int64_t steps,
                                                      int expected_pairs) {
  const scenario::Scenario scenario = scenario::load_scenario_string(yaml);
  Network alone(scenario, false), paired(scenario, true);
  EXPECT_EQ(paired.pairs(), expected_pairs);
  std::vector<AgentRecord> records_alone, records_paired;
  for (std::int64_t k = 0; k < steps; ++k) {
    std::optional<std::string> failure_alone, failure_paired;
    try {
      alone.step(records_alone);
    } catch (const std::exception& failure) {
      failure_alone = failure.what();
    }
    try {
      paired.step(records_paired);
    } catch (const std::exception& failure) {
      failure_paired = failure.what();
    }
    EXPECT_EQ(failure_alone, failure_paired) << "step " << k;
    EXPECT_EQ(records_alone.size(), records_paired.size()) << "step " << k;
    for (std::size_t i = 0; i < records_alone.size() && i < records_paired.size(); ++i)
      EXPECT_TRUE(SameRecord(records_alone[i], records_paired[i])) << "robot index " << i;
    if (failure_alone || failure_paired || ::testing::Test::HasFailure()) {
      for (std::size_t i = 0; i < alone.size(); ++i)
        expect_same_figures(alone.agent(i), paired.agent(i));
      return failure_alone;
    }
  }
  for (std::size_t i = 0; i < alone.size(); ++i)
    expect_same_figures(alone.agent(i), paired.agent(i));
  return std::nullopt;
}

// Case 2 whose pairs (robots 1+2, 3+4, 5+6) differ in gains: robot 2 the exact sign, robot 3
// the update law with s_hat, robot 5 a floor so high that it is active at most stages.
std::string mixed_case2() {
  std::string yaml = shipped_text("paper-case2-T0.02");
  yaml = replaced(yaml, "  - id: 2\n", "  - id: 2\n    controller: {sign: exact}\n");
  yaml = replaced(yaml, "  - id: 3\n", "  - id: 3\n    controller: {update_law: s_hat}\n");
  yaml = replaced(yaml, "  - id: 5\n", "  - id: 5\n    controller: {eigen_floor: 0.6}\n");
  return yaml;
}

TEST(AgentPair, PairsStepExactlyAsEachAgentAlone) {
  EXPECT_FALSE(expect_pairs_step_as_alone(mixed_case2(), 4000, 3));
}

TEST(AgentPair, TheFloorIsExercised) {
  // The pair test above means something for the floor only if the floor acts.
  const scenario::Scenario scenario = scenario::load_scenario_string(mixed_case2());
  Network paired(scenario, true);
  std::vector<AgentRecord> records;
  for (int k = 0; k < 200; ++k) paired.step(records);
  EXPECT_GT(paired.agent(4).metrics().floor_activations, 400);
}

TEST(AgentPair, PairsInAVerticalPlaneStepExactlyAsAlone) {
  std::string yaml = replaced(mixed_case2(), "gravity: 0.0", "gravity: 9.81");
  yaml = replaced(yaml, "ahat0: [1.0, 0.25, 0.15]", "ahat0: [1.0, 0.25, 0.15, 0.9, 0.3]");
  yaml = replaced(yaml, "center: [1.0, 0.25, 0.15]", "center: [1.0, 0.25, 0.15, 0.9, 0.3]");
  EXPECT_FALSE(expect_pairs_step_as_alone(yaml, 3000, 3));
}

TEST(AgentPair, ADivergingRunFailsAtTheSameRobotAndStepWithTheSameFigures) {
  // h = 20 ms is six times case 2's RK4 stability limit (docs/method.md §6.4): an inertia
  // matrix stops being positive definite, where a pair hands the step to each agent alone.
  const std::string yaml =
      replaced(shipped_text("paper-case2-T0.02"), "  step: 0.001", "  step: 0.02");
  const std::optional<std::string> failure = expect_pairs_step_as_alone(yaml, 1000, 3);
  ASSERT_TRUE(failure.has_value()) << "the run was expected to diverge";
  EXPECT_NE(failure->find("not positive definite"), std::string::npos) << *failure;
}

// The shipped network models (jitter, loss, bursts, drift and a measured trace on every
// edge), with the trace named by its full path so that the text loads from anywhere.
std::string network_models() {
  return replaced(shipped_text("network-models"), "network-delay-trace.csv",
                  std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/network-delay-trace.csv");
}

TEST(AgentPair, PairsWithNetworkModelsStepExactlyAsAlone) {
  EXPECT_FALSE(expect_pairs_step_as_alone(network_models(), 4000, 3));
}

TEST(AgentPair, ADivergingRunWithNetworkModelsReportsWhatAloneReports) {
  // A pair reads both robots' inputs, and so asks the second robot's channels a step ahead,
  // before the first takes its step: when that step ends the run, the second robot's figures
  // (samples decided, lost) must still be those of a robot that never read them. Robot 1's
  // observer, with a Lambda2 far too stiff for h = 20 ms, fails first, as a pair's first lane.
  std::string yaml = replaced(network_models(), "  step: 0.001", "  step: 0.02");
  yaml = replaced(yaml, "  - id: 1\n", "  - id: 1\n    controller: {lambda2: 5000.0}\n");
  const std::optional<std::string> failure = expect_pairs_step_as_alone(yaml, 1000, 3);
  ASSERT_TRUE(failure.has_value()) << "the run was expected to diverge";
}

TEST(AgentPair, SampledRobotsStepAlone) {
  const scenario::Scenario sampled = scenario::load_scenario_string(shipped_text("sampled-500hz"));
  std::vector<std::unique_ptr<Agent>> agents;
  for (const RobotSetup& robot : scenario::resolve_robots(sampled))
    agents.push_back(std::make_unique<Agent>(robot, make_simulated_robot(robot)));
  EXPECT_FALSE(AgentPair::can_pair(*agents[0], *agents[1]));
  EXPECT_THROW(AgentPair(*agents[0], *agents[1]), std::invalid_argument);
}

}  // namespace
}  // namespace consensus::method
