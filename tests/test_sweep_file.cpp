// Tests of the sweep file loader (docs/sweeps.md): values of ranges and random draws, the order
// of points, key paths applied where they point, fixed overrides, errors with their position.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>

#include "consensus/scenario/scenario.hpp"
#include "consensus/sweep/sweep_file.hpp"

namespace {

using consensus::sweep::LoadOptions;
using consensus::sweep::SweepFileError;
using consensus::sweep::SweepPlan;

class SweepFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("test_sweep_file-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  SweepPlan load(const std::string& yaml) {
    const std::string path = (dir_ / "sweep.yaml").string();
    std::ofstream(path) << yaml;
    LoadOptions options;
    options.scenario_dirs = {CONSENSUS_SOURCE_DIR "/launch/scenarios"};
    options.make_scenario = CONSENSUS_SOURCE_DIR "/tools/make-scenario";
    return consensus::sweep::load_sweep_file(path, options);
  }
  consensus::scenario::Scenario scenario_of(const SweepPlan& plan, std::size_t point) {
    return consensus::scenario::load_scenario_string(plan.points.at(point).scenario_text, "point");
  }

  std::filesystem::path dir_;
};

const char* kBase = "scenario: paper-case2-T0.02\n";

TEST_F(SweepFile, RangeValuesLandOnTheirDecimalValues) {
  const SweepPlan plan =
      load(std::string(kBase) + "axes:\n  graph.delay: {range: [0.0, 0.3, 0.1]}\n");
  ASSERT_EQ(plan.axes.size(), 1u);
  EXPECT_EQ(plan.axes[0].values, (std::vector<std::string>{"0.0", "0.1", "0.2", "0.3"}));
  ASSERT_EQ(plan.points.size(), 4u);
  // 0.1 + 0.2 would be 0.30000000000000004 s: not a whole number of 1 ms steps.
  EXPECT_EQ(scenario_of(plan, 3).edges[0].delay_steps, 300);
}

TEST_F(SweepFile, GridOrderIsFirstAxisSlowest) {
  const SweepPlan plan =
      load(std::string(kBase) +
           "axes:\n  graph.delay: [0.0, 0.1]\n  controller.alpha: [1.0, 2.0, 3.0]\n");
  ASSERT_EQ(plan.points.size(), 6u);
  EXPECT_EQ(plan.value(plan.points[1], 0), "0.0");
  EXPECT_EQ(plan.value(plan.points[1], 1), "2.0");
  EXPECT_EQ(plan.value(plan.points[3], 0), "0.1");
  EXPECT_EQ(plan.value(plan.points[3], 1), "1.0");
  const consensus::scenario::Scenario s = scenario_of(plan, 5);
  EXPECT_EQ(s.edges[0].delay_steps, 100);
  EXPECT_EQ(s.robots[0].gains.alpha, 3.0);
}

TEST_F(SweepFile, RandomDrawsAreSeededBoundedAndSharedAcrossCombinations) {
  const std::string yaml = std::string(kBase) +
                           "mode: random\nsamples: 50\naxes:\n"
                           "  controller.alpha: [1.0, 2.0]\n"
                           "  controller.K: {uniform: [10, 20], seed: 7}\n"
                           "  hardware.noise_seed: {uniform: [1, 3], seed: 8}\n";
  const SweepPlan a = load(yaml), b = load(yaml);
  ASSERT_EQ(a.points.size(), 100u);
  std::set<std::string> seeds;
  for (std::size_t p = 0; p < a.points.size(); ++p) {
    EXPECT_EQ(a.points[p].scenario_text, b.points[p].scenario_text);  // same seed, same bits
    const double k = std::stod(a.value(a.points[p], 1));
    EXPECT_GE(k, 10.0);
    EXPECT_LT(k, 20.0);
    seeds.insert(a.value(a.points[p], 2));
    // Sample k of alpha = 1 and of alpha = 2 draw the same K (common random numbers).
    if (p < 50) {
      EXPECT_EQ(a.value(a.points[p], 1), a.value(a.points[p + 50], 1));
    }
  }
  EXPECT_EQ(seeds, (std::set<std::string>{"1", "2", "3"}));  // integers in [lo, hi]
  const SweepPlan other = load(yaml.substr(0, yaml.find("seed: 7")) + "seed: 9}\n" +
                               "  hardware.noise_seed: {uniform: [1, 3], seed: 8}\n");
  EXPECT_NE(other.value(other.points[0], 1), a.value(a.points[0], 1));
}

TEST_F(SweepFile, NormalDrawsHaveTheirMeanAndSpread) {
  const SweepPlan plan =
      load(std::string(kBase) +
           "axes:\n  controller.alpha: {normal: [2.0, 0.1], seed: 3, samples: 400}\n");
  double sum = 0, sum2 = 0;
  for (const std::string& v : plan.axes[0].values) {
    sum += std::stod(v);
    sum2 += std::stod(v) * std::stod(v);
  }
  const double mean = sum / 400, sd = std::sqrt(sum2 / 400 - mean * mean);
  EXPECT_NEAR(mean, 2.0, 0.02);  // 4 standard errors
  EXPECT_NEAR(sd, 0.1, 0.015);
}

TEST_F(SweepFile, KeyPathsReachListItemsAndElements) {
  const SweepPlan plan = load(std::string(kBase) +
                              "set:\n  robots[4].q0[1]: 0.25\n"
                              "axes:\n  robots[2].links[1].mass: [0.5, 2.5]\n");
  ASSERT_EQ(plan.axes.size(), 1u);  // set is no axis
  const consensus::scenario::Scenario s = scenario_of(plan, 1);
  EXPECT_EQ(s.robots[2].links[1].mass, 2.5);
  EXPECT_EQ(s.robots[2].links[0].mass, 1.5);  // its neighbours untouched
  EXPECT_EQ(s.robots[4].q0[1], 0.25);
  EXPECT_EQ(s.robots[4].q0[0], 0.5);
}

TEST_F(SweepFile, GeneratedGraphsFollowTheGenerateAxes) {
  const SweepPlan plan = load(
      "scenario: {generate: {robots: 4, horizon: 1}}\n"
      "axes:\n  generate.robots: [3, 5]\n  generate.seed: [1, 2]\n");
  ASSERT_EQ(plan.points.size(), 4u);
  EXPECT_EQ(scenario_of(plan, 0).robots.size(), 3u);
  EXPECT_EQ(scenario_of(plan, 3).robots.size(), 5u);
  EXPECT_EQ(scenario_of(plan, 2).name, "generated-N5-s1");
}

TEST_F(SweepFile, AScenarioNextToTheSweepFileComesBeforeTheShippedOne) {
  std::ifstream shipped(CONSENSUS_SOURCE_DIR "/launch/scenarios/paper-case2-T0.02.yaml");
  std::string text((std::istreambuf_iterator<char>(shipped)), std::istreambuf_iterator<char>());
  const std::string from = "horizon: 20.0", to = "horizon: 10.0";
  ASSERT_NE(text.find(from), std::string::npos);
  text.replace(text.find(from), from.size(), to);
  std::string checkpoints = "checkpoints: [1, 2, 5, 10, 20]";
  ASSERT_NE(text.find(checkpoints), std::string::npos);
  text.replace(text.find(checkpoints), checkpoints.size(), "checkpoints: [1, 2, 5, 10]");
  std::ofstream(dir_ / "paper-case2-T0.02.yaml") << text;
  const SweepPlan local = load("scenario: paper-case2-T0.02.yaml\naxes:\n  graph.delay: [0.1]\n");
  EXPECT_EQ(scenario_of(local, 0).horizon(), 10.0);
  std::filesystem::remove(dir_ / "paper-case2-T0.02.yaml");
  const SweepPlan shipped_plan =
      load("scenario: paper-case2-T0.02.yaml\naxes:\n  graph.delay: [0.1]\n");
  EXPECT_EQ(scenario_of(shipped_plan, 0).horizon(), 20.0);
}

TEST_F(SweepFile, ErrorsNameLineColumnAndCause) {
  try {
    load(std::string(kBase) + "axes:\n  graph.delay: [0.02]\n  controller.alhpa: [1.0]\n");
    FAIL() << "an unknown key path was accepted";
  } catch (const SweepFileError& e) {
    EXPECT_EQ(e.line(), 4);
    EXPECT_EQ(e.field(), "controller.alhpa");
    EXPECT_NE(e.problem().find("unknown key 'alhpa'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(load(std::string(kBase) + "axes:\n  robots[0].id: [1.5]\n"), SweepFileError);
  EXPECT_THROW(load(std::string(kBase) + "axes:\n  time: [1]\n"), SweepFileError);
  EXPECT_THROW(load(std::string(kBase) + "axes: {}\n"), SweepFileError);
}

}  // namespace
