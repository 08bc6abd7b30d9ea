// Real-time factor of the reference simulator (sim-seconds per wall-second, one core) on the
// paper's 6-robot scenarios, including CSV output. Target (issue "Method core"): >= 100x.
//   ./build/bin/bench_simulator
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "consensus/agent.hpp"
#include "consensus/scenario.hpp"
#include "consensus/simulator.hpp"

namespace {

const char* const kScenarios[] = {"paper-case1", "paper-case2-T0.02", "paper-case2-T1"};

void BM_Simulate(benchmark::State& state) {
  const std::string name = kScenarios[state.range(0)];
  const consensus::Scenario scenario = consensus::load_scenario_file(
      std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/" + name + ".yaml");
  const auto dir =
      std::filesystem::temp_directory_path() / ("consensus-bench-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (auto _ : state) {
    const auto outcome = consensus::simulate(scenario, dir.string());
    if (!outcome.failure.empty()) state.SkipWithError(outcome.failure.c_str());
  }
  std::filesystem::remove_all(dir);
  state.SetLabel(name);
  state.counters["realtime_factor"] = benchmark::Counter(
      scenario.horizon() * double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Simulate)->DenseRange(0, 2)->Unit(benchmark::kMillisecond)->UseRealTime();

// One agent step (4 RK4 stages of plant + observer + controller) of a robot with two delayed
// in-neighbours: the unit of work of both the simulator and a DDS agent.
void BM_AgentStep(benchmark::State& state) {
  const consensus::Scenario scenario = consensus::load_scenario_file(
      std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/paper-case2-T0.02.yaml");
  std::vector<consensus::Agent> agents;
  for (const auto& robot : consensus::resolve_robots(scenario)) agents.emplace_back(robot);
  consensus::Agent& agent = agents[0];
  auto feed = [&] {
    for (int sender : agent.in_neighbours()) {
      consensus::Sample s = agents[std::size_t(scenario.robot_index(sender))].sample();
      s.step = agent.queue(sender).newest() + 1;
      agent.receive(s);
    }
  };
  for (int i = 0; i < 25; ++i) feed();
  for (auto _ : state) {
    feed();
    benchmark::DoNotOptimize(agent.step());
  }
}
BENCHMARK(BM_AgentStep);

}  // namespace

BENCHMARK_MAIN();
