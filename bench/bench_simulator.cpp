// Speed of the reference simulator in x real time (simulated seconds per second, one core) on
// the paper's 6-robot scenarios, including CSV output. Target (docs/scaling.md, "The
// reference simulator"): >= 250x. BM_SimulateGenerated shows the cost is linear in the number
// of edges up to 1000 robots (ns per agent step and per edge step stay flat).
//   ./build/bin/bench_simulator --benchmark_filter=BM_Simulate/ --benchmark_repetitions=15
//       --benchmark_min_time=0.01
// Figures and how they were taken: docs/scaling.md, "The reference simulator".
#include <benchmark/benchmark.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/method/agent_pair.hpp"
#include "consensus/scenario/scenario.hpp"
#include "consensus/sim/simulator.hpp"

namespace {

const char* const kScenarios[] = {"paper-case1", "paper-case2-T0.02", "paper-case2-T1"};

double thread_cpu_seconds() {
  timespec now{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return double(now.tv_sec) + 1e-9 * double(now.tv_nsec);
}

// A fresh folder of the benchmark's own (mkdtemp): removing it at the end removes only what the
// benchmark made.
std::filesystem::path fresh_temp_dir(const std::string& prefix) {
  std::string pattern = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
  if (!::mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed for " + pattern);
  return pattern;
}

// The simulator's speed, as consensus-sim sees it (docs/scaling.md, "The reference simulator"):
// every iteration writes a fresh run folder, as the program does, not over the last
// iteration's files (truncating files ext4 has just written makes a close start their
// write-back, work the program does not do).
// The time of an iteration is that of simulate() alone (manual time: the folder's removal is
// not in it). Counters, in x real time (simulated seconds per second, no unit):
// x_realtime by wall time, x_realtime_cpu by the thread's CPU time, which other load on a
// shared machine inflates less. This VM's speed varies by up to 2x from minute to minute
// (docs/scaling.md), so compare builds by the max of many short repetitions, alternated:
//   bench_simulator --benchmark_filter=BM_Simulate/ --benchmark_repetitions=15
//                   --benchmark_min_time=0.01
void BM_Simulate(benchmark::State& state) {
  const std::string name = kScenarios[state.range(0)];
  const consensus::scenario::Scenario scenario = consensus::scenario::load_scenario_file(
      std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/" + name + ".yaml");
  const std::filesystem::path base = fresh_temp_dir("consensus-bench");
  const std::filesystem::path dir = base / "run";
  double wall = 0.0, cpu = 0.0;
  for (auto _ : state) {
    std::filesystem::create_directories(dir);
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = thread_cpu_seconds();
    const auto outcome = consensus::sim::simulate(scenario, dir.string());
    const double cpu_seconds = thread_cpu_seconds() - cpu_start;
    const std::chrono::duration<double> seconds = std::chrono::steady_clock::now() - start;
    state.SetIterationTime(seconds.count());
    wall += seconds.count();
    cpu += cpu_seconds;
    if (!outcome.failure.empty()) state.SkipWithError(outcome.failure.c_str());
    std::filesystem::remove_all(dir);
  }
  std::filesystem::remove_all(base);
  state.SetLabel(name);
  const double simulated = scenario.horizon() * double(state.iterations());
  state.counters["x_realtime"] = simulated / wall;
  state.counters["x_realtime_cpu"] = simulated / cpu;
}
double smallest(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }
double largest(const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); }
BENCHMARK(BM_Simulate)
    ->DenseRange(0, 2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->ComputeStatistics("min", smallest)
    ->ComputeStatistics("max", largest);

// A network model's cost (docs/networks.md, target: at most 10 %): case 2 as shipped (0) and
// with uniform jitter 0..50 ms and 25 % Bernoulli loss on every edge (1). CPU time of the
// process, so that other load on the machine does not enter the comparison.
void BM_NetworkModel(benchmark::State& state) {
  const std::string path =
      std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/paper-case2-T0.02.yaml";
  std::string text = consensus::scenario::load_scenario_file(path).source_text;
  if (state.range(0) == 1) {
    const auto at = text.find("\ngraph:");
    if (at == std::string::npos) throw std::runtime_error(path + " has no graph: line");
    text.insert(text.find('\n', at + 1) + 1,
                "  network: {jitter: {distribution: uniform, max: 0.05}, loss: {model: "
                "bernoulli, p: 0.25}}\n");
  }
  const consensus::scenario::Scenario scenario =
      consensus::scenario::load_scenario_string(text, path);
  if (scenario.has_network_model() != (state.range(0) == 1))
    throw std::runtime_error("the network model was not added");
  const std::filesystem::path dir = fresh_temp_dir("consensus-bench-net");
  for (auto _ : state) {
    const auto outcome = consensus::sim::simulate(scenario, dir.string());
    if (!outcome.failure.empty()) state.SkipWithError(outcome.failure.c_str());
  }
  std::filesystem::remove_all(dir);
  state.SetLabel(state.range(0) == 1 ? "case 2, jitter 50 ms + 25 % loss" : "case 2, constant");
}
BENCHMARK(BM_NetworkModel)
    ->DenseRange(0, 1)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime();

// Case 2's agents, each fed its in-neighbours' next samples by hand (no simulator around them):
// what the agent-step benchmarks below step.
struct CaseTwoAgents {
  CaseTwoAgents()
      : scenario(consensus::scenario::load_scenario_file(
            std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/paper-case2-T0.02.yaml")) {
    for (const auto& robot : consensus::scenario::resolve_robots(scenario))
      agents.emplace_back(robot);
  }
  void feed(consensus::method::Agent& agent) {
    for (int sender : agent.in_neighbours()) {
      consensus::method::Sample s = agents[std::size_t(scenario.robot_index(sender))].sample();
      s.step = agent.queue(sender).newest() + 1;
      agent.receive(s);
    }
  }
  consensus::scenario::Scenario scenario;
  std::vector<consensus::method::Agent> agents;
};

// One agent step (4 RK4 stages of plant + observer + controller) of a robot with two delayed
// in-neighbours: the unit of work of both the simulator and a DDS agent.
void BM_AgentStep(benchmark::State& state) {
  CaseTwoAgents net;
  consensus::method::Agent& agent = net.agents[0];
  for (int i = 0; i < 25; ++i) net.feed(agent);
  for (auto _ : state) {
    net.feed(agent);
    benchmark::DoNotOptimize(agent.step());
  }
}
BENCHMARK(BM_AgentStep);

// Robots 1 and 2 of case 2 stepped as one AgentPair (docs/scaling.md, "Two robots per
// register"): one iteration is both robots' step, to compare with two BM_AgentStep.
void BM_AgentPairStep(benchmark::State& state) {
  CaseTwoAgents net;
  consensus::method::Agent &a = net.agents[0], &b = net.agents[1];
  consensus::method::AgentPair pair(a, b);
  for (int i = 0; i < 25; ++i) net.feed(a), net.feed(b);
  for (auto _ : state) {
    net.feed(a);
    net.feed(b);
    pair.compute();
    benchmark::DoNotOptimize(pair.take_step(0));
    benchmark::DoNotOptimize(pair.take_step(1));
  }
}
BENCHMARK(BM_AgentPairStep);

// Generated networks (tools/make-scenario: two-joint arms, a ring plus random chords, delays of
// 0/5/13/40 steps): robots N = range(0), edges about range(1)/2 * N (3: ~1.5N, 6: ~3N), a
// 0.2 s horizon (200 steps), CSV rows every 10 steps into a temporary folder. Each iteration is
// a whole simulate(): set-up, per-robot files and metrics included.
void BM_SimulateGenerated(benchmark::State& state) {
  const int robots = int(state.range(0));
  const int chords = int(state.range(1)) * robots / 2 - robots;  // besides the ring's N edges
  const std::filesystem::path dir = fresh_temp_dir("consensus-bench-gen");
  const std::string yaml = (dir / "scenario.yaml").string();
  const std::string command = "python3 " + std::string(CONSENSUS_SOURCE_DIR) +
                              "/tools/make-scenario --robots " + std::to_string(robots) +
                              " --chords " + std::to_string(chords) +
                              " --seed 1 --horizon 0.2 --out " + yaml;
  if (std::system(command.c_str()) != 0) {
    state.SkipWithError(("failed: " + command).c_str());
    std::filesystem::remove_all(dir);
    return;
  }
  const consensus::scenario::Scenario scenario = consensus::scenario::load_scenario_file(yaml);
  const std::string out = (dir / "run").string();
  std::filesystem::create_directories(out);
  for (auto _ : state) {
    const auto outcome = consensus::sim::simulate(scenario, out);
    if (!outcome.failure.empty()) state.SkipWithError(outcome.failure.c_str());
  }
  std::filesystem::remove_all(dir);
  const double runs = double(state.iterations()), steps = double(scenario.steps);
  const double edges = double(scenario.edges.size());
  state.counters["edges"] = edges;
  // Inverted rates: seconds per agent step and per edge step (one sample over one edge).
  state.counters["per_agent_step"] = benchmark::Counter(
      runs * steps * robots, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["per_edge_step"] = benchmark::Counter(
      runs * steps * edges, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_SimulateGenerated)
    ->ArgsProduct({{10, 100, 300, 1000}, {3, 6}})
    ->Unit(benchmark::kMillisecond);  // rates over CPU time: one thread, less noise from others

}  // namespace

BENCHMARK_MAIN();
