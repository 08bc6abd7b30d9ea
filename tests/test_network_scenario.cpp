// The network keys of a scenario (docs/networks.md, docs/scenario.md): graph.network defaults,
// edges[].network overrides key by key, graph.network_seed, traces, replays, and every bad value
// refused as "file:line:column: field: problem"; and what the simulator makes of them: same seed
// same bits, another seed other bits, no model the constant-delay bits, loss near its rate.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "consensus/method/agent.hpp"
#include "consensus/run/network_output.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/scenario/preflight.hpp"
#include "consensus/scenario/scenario.hpp"
#include "consensus/sim/simulator.hpp"

using consensus::method::Agent;
using consensus::method::JitterDistribution;
using consensus::method::LossModel;
using consensus::method::RobotSetup;
using consensus::method::Sample;
using consensus::run::is_output_step;
using consensus::run::make_edge_rows_writer;
using consensus::run::robot_edge_rows_file;
using consensus::run::robot_edge_rows_name;
using consensus::run::summarize_run;
using consensus::run::write_text_file;
namespace check_code = consensus::scenario::check_code;
using consensus::scenario::EdgeSpec;
using consensus::scenario::Finding;
using consensus::scenario::load_scenario_file;
using consensus::scenario::load_scenario_string;
using consensus::scenario::PreflightReport;
using consensus::scenario::resolve_robot;
using consensus::scenario::resolve_robots;
using consensus::scenario::Scenario;
using consensus::scenario::ScenarioError;
using consensus::scenario::Severity;
using consensus::sim::simulate;
using consensus::sim::SimulationOutcome;

namespace consensus {
namespace {

namespace fs = std::filesystem;

// Three robots on a ring, delay 2 steps; `graph_extra` goes under graph:, `edge_12` is the
// first edge's entry.
std::string scenario_text(const std::string& graph_extra, const std::string& edge_12 = "\"1 -> 2\"",
                          const std::string& horizon = "0.5", const std::string& output = "") {
  return "name: net\n"
         "time: {step: 0.001, horizon: " +
         horizon +
         "}\n"
         "controller: {alpha: 2.0, K: 15.0, Gamma: 0.01, lambda1: 4.0, lambda2: 200.0}\n"
         "retraction: {enabled: false}\n"
         "robots:\n"
         "  - {id: 1, links: [{mass: 1.0, length: 1.0}, {mass: 0.8, length: 0.8}], q0: [0.9, "
         "-0.5], ahat0: [1.0, 0.25, 0.15]}\n"
         "  - {id: 2, links: [{mass: 1.2, length: 0.9}, {mass: 1.0, length: 0.7}], q0: [-0.6, "
         "0.9], ahat0: [1.0, 0.25, 0.15]}\n"
         "  - {id: 3, links: [{mass: 1.5, length: 1.1}, {mass: 0.9, length: 0.9}], q0: [0.3, "
         "1.4], ahat0: [1.0, 0.25, 0.15]}\n"
         "graph:\n"
         "  delay: 0.002\n" +
         graph_extra +
         "  edges:\n"
         "    - " +
         edge_12 +
         "\n"
         "    - \"2 -> 3\"\n"
         "    - \"3 -> 1\"\n" +
         output;
}

std::string error_of(const std::string& text, const std::string& name = "net.yaml") {
  try {
    load_scenario_string(text, name);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "(accepted)";
}

std::string error_of_file(const std::string& path) {
  try {
    load_scenario_file(path);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(NetworkScenario, NoNetworkKeysMeansNoModel) {
  const Scenario s = load_scenario_string(scenario_text(""));
  EXPECT_FALSE(s.has_network_model());
  EXPECT_EQ(s.network_seed, 1u);
  EXPECT_FALSE(s.output.network_trace);
  for (const EdgeSpec& e : s.edges) EXPECT_TRUE(e.network.empty());
}

TEST(NetworkScenario, EdgesOverrideGraphNetworkKeyByKey) {
  const Scenario s = load_scenario_string(scenario_text(
      "  network_seed: 7\n"
      "  network:\n"
      "    jitter: {distribution: uniform, max: 0.01}\n"
      "    loss: {model: bernoulli, p: 0.2}\n",
      "{from: 1, to: 2, network: {loss: {model: gilbert_elliott, p: 0.1, r: 0.4, h: 0.3}}}"));
  EXPECT_EQ(s.network_seed, 7u);
  const EdgeSpec& e12 = s.edges[std::size_t(s.edges[0].from == 1 ? 0 : 1)];
  ASSERT_EQ(e12.from, 1);
  EXPECT_EQ(e12.network.jitter.distribution, JitterDistribution::Uniform);  // from graph.network
  EXPECT_EQ(e12.network.loss.model, LossModel::GilbertElliott);             // its own
  EXPECT_EQ(e12.network.loss.r, 0.4);
  EXPECT_EQ(e12.network.loss.h, 0.3);
  EXPECT_EQ(e12.network.loss.k, 1.0);  // netem's default
  for (const EdgeSpec& e : s.edges) {
    if (e.from != 1) {
      EXPECT_EQ(e.network.loss.model, LossModel::Bernoulli);
    }
  }
  const RobotSetup robot = resolve_robot(s, 2);
  EXPECT_EQ(robot.in_edges[0].network_seed, 7u);
  EXPECT_EQ(robot.in_edges[0].network.loss.model, LossModel::GilbertElliott);
}

TEST(NetworkScenario, NormalJitterDefaults) {
  const Scenario s = load_scenario_string(
      scenario_text("  network: {jitter: {distribution: normal, max: 0.012}}\n"));
  EXPECT_DOUBLE_EQ(s.edges[0].network.jitter.mean, 0.006);
  EXPECT_DOUBLE_EQ(s.edges[0].network.jitter.sd, 0.002);
}

TEST(NetworkScenario, BadValuesNameFileLineColumnAndField) {
  const auto has = [](const std::string& message, const std::string& part) {
    EXPECT_NE(message.find(part), std::string::npos) << message;
  };
  has(error_of(scenario_text("  network: {jitter: {distribution: uniform, max: -0.01}}\n")),
      "net.yaml:11:");
  has(error_of(scenario_text("  network: {jitter: {distribution: uniform, max: -0.01}}\n")),
      "graph.network.jitter.max: must not be negative");
  has(error_of(scenario_text("  network: {loss: {model: bernoulli, p: 1.2}}\n")),
      "graph.network.loss.p: must be a probability in [0, 1], got 1.2");
  has(error_of(scenario_text("  network: {jitter: {distribution: gauss, max: 0.01}}\n")),
      "graph.network.jitter.distribution: must be 'uniform', 'normal' or 'pareto', got 'gauss'");
  has(error_of(scenario_text("  network: {loss: {model: gilbert_elliott, p: 0.1, r: 0}}\n")),
      "never leaves the bad state");
  has(error_of(scenario_text("  network: {loss: {model: bernoulli, p: 0.1, r: 0.5}}\n")),
      "graph.network.loss.r: bernoulli loss has p only");
  has(error_of(scenario_text("  network: {jitter: {distribution: uniform, max: 0.01, sd: 1}}\n")),
      "graph.network.jitter.sd: a uniform jitter is given by max alone");
  has(error_of(
          scenario_text("  network: {jitter: {distribution: normal, max: 0.01, mean: 0.02}}\n")),
      "graph.network.jitter.mean: must be in [0, max = 0.01]");
  has(error_of(scenario_text("  network: {lag: 1}\n")), "graph.network.lag: unknown key");
  has(error_of(scenario_text("  network: {variation: {periodic: {amplitude: 0.01, period: 0}}}\n")),
      "graph.network.variation.periodic.period: must be positive");
  has(error_of(scenario_text("  network: {variation: {}}\n")),
      "give exactly one of periodic and trace");
  has(error_of(scenario_text("  network_seed: -1\n")), "graph.network_seed: must be >= 0");
  has(error_of(scenario_text("", "{from: 1, to: 2, network: {trace: runs/x}}")),
      "graph.edges[0].network.trace: a replayed run is the whole graph's network");
}

class TraceFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("consensus-net-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    std::ofstream((dir_ / name).string()) << text;
    return (dir_ / name).string();
  }
  fs::path dir_;
};

TEST_F(TraceFiles, VariationTraceIsReadAndCheckedRelativeToTheScenario) {
  std::string rows = "step,delay\n";
  for (int k = 0; k <= 500; ++k)
    rows += std::to_string(k) + "," + (k == 3 ? "lost" : "0.004") + "\n";
  write("delays.csv", rows);
  const std::string scenario =
      write("s.yaml", scenario_text("  network: {variation: {trace: delays.csv}}\n"));
  const Scenario s = load_scenario_file(scenario);
  ASSERT_TRUE(s.edges[0].network.variation.trace);
  EXPECT_EQ(s.edges[0].network.variation.trace->size(), 501u);
  EXPECT_LT((*s.edges[0].network.variation.trace)[3], 0.0);  // lost

  write("short.csv", "step,delay\n0,0.001\n1,0.001\n");
  const std::string short_one =
      write("short.yaml", scenario_text("  network: {variation: {trace: short.csv}}\n"));
  EXPECT_NE(error_of_file(short_one).find("is short: it has 2 samples, the run sends 501"),
            std::string::npos)
      << error_of_file(short_one);
  write("words.csv", "step,delay\n0,0.001\n1,soon\n");
  const std::string words =
      write("words.yaml", scenario_text("  network: {variation: {trace: words.csv}}\n"));
  EXPECT_NE(error_of_file(words).find("line 3: the delay is not a number of seconds or 'lost'"),
            std::string::npos)
      << error_of_file(words);
  const std::string missing =
      write("missing.yaml", scenario_text("  network: {variation: {trace: nothere.csv}}\n"));
  EXPECT_NE(error_of_file(missing).find("graph.network.variation.trace: cannot open"),
            std::string::npos)
      << error_of_file(missing);
}

// ---------------------------------------------------------------------------------------------
// The simulator with network models.

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

class Runs : public TraceFiles {
 protected:
  std::string run(const std::string& text, const std::string& name) {
    const Scenario s = load_scenario_string(text, (dir_ / (name + ".yaml")).string());
    const fs::path out = dir_ / name;
    fs::create_directories(out);
    const SimulationOutcome outcome = simulate(s, out.string());
    EXPECT_EQ(outcome.failure, "");
    return out.string();
  }
  std::string csvs(const std::string& out) {
    return read_text(fs::path(out) / "robot_1.csv") + read_text(fs::path(out) / "robot_2.csv") +
           read_text(fs::path(out) / "robot_3.csv");
  }
};

TEST_F(Runs, SameSeedSameBitsOtherSeedOtherBits) {
  const std::string model =
      "  network: {jitter: {distribution: uniform, max: 0.01}, loss: {model: bernoulli, p: 0.2}}\n";
  const std::string a = csvs(run(scenario_text(model + "  network_seed: 7\n"), "a"));
  const std::string again = csvs(run(scenario_text(model + "  network_seed: 7\n"), "again"));
  const std::string other = csvs(run(scenario_text(model + "  network_seed: 8\n"), "other"));
  const std::string constant = csvs(run(scenario_text(""), "constant"));
  EXPECT_EQ(a, again);
  EXPECT_NE(a, other);
  EXPECT_NE(a, constant);
}

TEST_F(Runs, AModelWithoutEffectGivesTheConstantDelayBits) {
  // A zero jitter and a loss of 0 go through the model path (EdgeChannel::used, lookup_used)
  // and must give exactly the constant-delay bits, continuous and sampled.
  const std::string idle =
      "  network: {jitter: {distribution: uniform, max: 0}, loss: {model: bernoulli, p: 0}}\n";
  EXPECT_EQ(csvs(run(scenario_text(idle), "idle")), csvs(run(scenario_text(""), "plain")));
  const std::string sampled = "control: {mode: sampled}\n";
  EXPECT_EQ(csvs(run(scenario_text(idle) + sampled, "idle-sampled")),
            csvs(run(scenario_text("") + sampled, "plain-sampled")));
}

TEST_F(Runs, EdgeFiguresAndTheTraceSayWhatHappened) {
  const std::string out =
      run(scenario_text("  network: {jitter: {distribution: uniform, max: 0.01}, loss: {model: "
                        "bernoulli, p: 0.2}}\n",
                        "\"1 -> 2\"", "2.0", "output: {network_trace: true}\n"),
          "figures");
  const Scenario s = load_scenario_string(
      scenario_text("  network: {jitter: {distribution: uniform, max: 0.01}, loss: {model: "
                    "bernoulli, p: 0.2}}\n",
                    "\"1 -> 2\"", "2.0", "output: {network_trace: true}\n"));
  summarize_run(out, s, "");
  const nlohmann::json summary = nlohmann::json::parse(read_text(fs::path(out) / "summary.json"));
  ASSERT_EQ(summary["edges"].size(), 3u);
  for (const nlohmann::json& e : summary["edges"]) {
    const double samples = e["samples"].get<double>();
    EXPECT_EQ(samples, 2000 - 2 + 1);  // samples 0 .. K - n
    const double rate = e["lost"].get<double>() / samples;
    EXPECT_NEAR(rate, 0.2, 3 * std::sqrt(0.2 * 0.8 / samples)) << e.dump();
    EXPECT_DOUBLE_EQ(e["delay_min"].get<double>(), 0.002);
    EXPECT_GT(e["delay_mean"].get<double>(), 0.002);
    EXPECT_GE(e["delay_max"].get<double>(), 0.012);
  }
  // network.csv: a header and one row per step and edge; the parts are gone.
  std::ifstream trace(fs::path(out) / "network.csv");
  std::string line;
  std::getline(trace, line);
  EXPECT_EQ(line, "step,from,to,used,delay,lost");
  int rows = 0, lost = 0;
  while (std::getline(trace, line)) {
    ++rows;
    lost += line.back() == '1';
  }
  EXPECT_EQ(rows, 3 * 2001);
  EXPECT_GT(lost, 0);
  EXPECT_FALSE(fs::exists(fs::path(out) / "robot_2_network.csv"));
}

// What an agent writes for the launcher's run.mcap (docs/recording.md): without
// output.network_trace, robot_<id>_edges.csv holds the trace's rows at the CSV rows only, and
// they reach the file every 64 CSV rows, as the CSV's do; with it, the trace itself; without a
// model, nothing.
TEST_F(Runs, AnAgentsEdgeRowsAreTheTracesRowsAtItsCsvRows) {
  const std::string model =
      "  network: {jitter: {distribution: uniform, max: 0.01}, loss: {model: bernoulli, p: "
      "0.2}}\n";
  const std::string every = "output: {every: 10}\n";
  const Scenario rows = load_scenario_string(scenario_text(model, "\"1 -> 2\"", "2.0", every));
  const Scenario traced = load_scenario_string(
      scenario_text(model, "\"1 -> 2\"", "2.0", "output: {every: 10, network_trace: true}\n"));
  const Scenario plain = load_scenario_string(scenario_text("", "\"1 -> 2\"", "2.0", every));
  EXPECT_EQ(robot_edge_rows_file(rows, 2), "robot_2_edges.csv");
  EXPECT_EQ(robot_edge_rows_file(traced, 2), "robot_2_network.csv");
  EXPECT_EQ(robot_edge_rows_file(plain, 2), "");
  const std::vector<RobotSetup> setups = resolve_robots(rows);
  EXPECT_EQ(make_edge_rows_writer(plain, dir_.string(), setups[1]), nullptr);
  // Robot 2 of the ring, stepped as the simulator does, writing both files.
  const fs::path a = dir_ / "edge-rows", b = dir_ / "edge-trace";
  fs::create_directories(a);
  fs::create_directories(b);
  std::vector<std::unique_ptr<Agent>> agents;
  for (const RobotSetup& r : setups) agents.push_back(std::make_unique<Agent>(r));
  auto row_writer = make_edge_rows_writer(rows, a.string(), setups[1]);
  auto trace_writer = make_edge_rows_writer(traced, b.string(), setups[1]);
  ASSERT_NE(row_writer, nullptr);
  ASSERT_NE(trace_writer, nullptr);
  auto lines = [](const fs::path& file) {
    std::vector<std::string> out;
    std::ifstream in(file);
    for (std::string line; std::getline(in, line);) out.push_back(line);
    return out;
  };
  Sample sample;
  auto publish = [&] {
    for (std::size_t i = 0; i < agents.size(); ++i) {
      agents[i]->sample_into(sample);
      agents[(i + 1) % agents.size()]->receive(sample);  // 1 -> 2 -> 3 -> 1
    }
  };
  publish();
  std::int64_t written_rows = 0;
  for (std::int64_t k = 0; k < rows.steps; ++k) {
    for (auto& agent : agents) agent->step();
    row_writer->write(k, *agents[1]);
    trace_writer->write(k, *agents[1]);
    publish();
    if (is_output_step(rows, k) && ++written_rows == 64) {  // one edge: a row per CSV row
      EXPECT_EQ(lines(a / "robot_2_edges.csv").size(), 1u + 64u) << "not followable";
    }
  }
  row_writer->write(rows.steps, *agents[1]);
  trace_writer->write(rows.steps, *agents[1]);
  row_writer->close();
  trace_writer->close();
  const std::vector<std::string> trace = lines(b / "robot_2_network.csv");
  std::vector<std::string> expected = {trace.front()};
  int lost = 0;
  for (std::size_t r = 1; r < trace.size(); ++r)
    if (is_output_step(rows, std::stoll(trace[r]))) {
      expected.push_back(trace[r]);
      lost += trace[r].back() == '1';
    }
  EXPECT_EQ(trace.size(), 1u + 2001u);
  EXPECT_EQ(expected.size(), 1u + 201u);
  EXPECT_GT(lost, 10);
  EXPECT_EQ(lines(a / "robot_2_edges.csv"), expected);
  // The summary removes them (run.mcap has them); it merges the trace as before.
  fs::remove(a / "robot_2_edges.csv");
  const std::string out = run(scenario_text(model, "\"1 -> 2\"", "2.0", every), "summarized");
  for (int id : {1, 2, 3}) write_text_file((fs::path(out) / robot_edge_rows_name(id)).string(), "");
  summarize_run(out, rows, "");
  for (int id : {1, 2, 3}) EXPECT_FALSE(fs::exists(fs::path(out) / robot_edge_rows_name(id)));
  EXPECT_TRUE(fs::exists(fs::path(out) / "summary.json"));
}

// A real-time agent's rows carry the measured latency (docs/recording.md, "Edges"): a column of
// its own, empty where none was measured; network.csv merges parts of one header only.
TEST_F(Runs, RealTimeEdgeRowsCarryTheLatencyColumn) {
  const Scenario traced = load_scenario_string(
      scenario_text("", "\"1 -> 2\"", "0.01", "output: {every: 1, network_trace: true}\n"));
  const std::vector<RobotSetup> setups = resolve_robots(traced);
  const fs::path out = dir_ / "latency";
  fs::create_directories(out);
  std::vector<std::unique_ptr<Agent>> agents;
  for (const RobotSetup& r : setups) agents.push_back(std::make_unique<Agent>(r));
  std::vector<std::unique_ptr<run::NetworkTraceWriter>> writers;
  for (const RobotSetup& r : setups)
    writers.push_back(make_edge_rows_writer(traced, out.string(), r, true));
  Sample sample;
  auto publish = [&] {
    for (std::size_t i = 0; i < agents.size(); ++i) {
      agents[i]->sample_into(sample);
      agents[(i + 1) % agents.size()]->receive(sample);
    }
  };
  publish();
  const std::vector<std::int64_t> measured = {1234}, none = {run::kNoLatency};
  for (std::int64_t k = 0; k < traced.steps; ++k) {
    for (std::size_t i = 0; i < agents.size(); ++i) {
      agents[i]->step();
      writers[i]->write(k, *agents[i], k % 2 ? &none : &measured);
    }
    publish();
  }
  for (auto& w : writers) w->close();
  std::ifstream part(out / "robot_2_network.csv");
  std::string line;
  std::getline(part, line);
  EXPECT_EQ(line, "step,from,to,used,delay,lost,latency_ns");
  std::getline(part, line);
  EXPECT_EQ(line.substr(line.rfind(',')), ",1234") << line;
  std::getline(part, line);
  EXPECT_EQ(line.back(), ',') << "no latency measured: an empty cell, " << line;
  run::merge_network_trace(out.string(), traced);
  std::ifstream merged(out / "network.csv");
  std::getline(merged, line);
  EXPECT_EQ(line, "step,from,to,used,delay,lost,latency_ns");
  // Parts of different headers are not one run's.
  for (const RobotSetup& r : setups)
    run::NetworkTraceWriter((out / run::robot_network_trace_name(r.id)).string(), r, nullptr,
                            r.id != 2)
        .close();
  EXPECT_THROW(run::merge_network_trace(out.string(), traced), std::runtime_error);
}

TEST_F(Runs, AReplayedTraceGivesTheBitsOfTheRunItCameFrom) {
  const std::string model =
      "  network: {jitter: {distribution: uniform, max: 0.01}, loss: {model: gilbert_elliott, "
      "p: 0.1, r: 0.3}}\n";
  const std::string out =
      run(scenario_text(model, "\"1 -> 2\"", "0.5", "output: {network_trace: true}\n"), "recorded");
  const Scenario s = load_scenario_string(
      scenario_text(model, "\"1 -> 2\"", "0.5", "output: {network_trace: true}\n"));
  summarize_run(out, s, "");
  const std::string replayed = run(scenario_text("  network: {trace: " + out + "}\n"), "replayed");
  EXPECT_EQ(csvs(out), csvs(replayed));
  // A replay that does not fit is refused.
  EXPECT_NE(error_of(scenario_text("  network: {trace: " + out + "}\n", "\"1 -> 2\"", "0.6"))
                .find("is short"),
            std::string::npos);
  EXPECT_NE(error_of(scenario_text("  network: {trace: " + dir_.string() + "/nothing}\n"))
                .find("cannot open"),
            std::string::npos);
}

TEST(NetworkCheck, TheCheckKnowsTheModels) {
  const Scenario s = load_scenario_string(scenario_text(
      "  network: {jitter: {distribution: uniform, max: 0.0101}, loss: {model: bernoulli, p: "
      "0.1}}\n"));
  const PreflightReport r = preflight(s);
  const Finding* range = r.find(check_code::kNetworkDelayRange);
  ASSERT_NE(range, nullptr);
  EXPECT_NE(range->message.find("delay 0.002 .. 0.013 s"), std::string::npos) << range->message;
  EXPECT_NE(r.find(check_code::kNetworkTimeVarying), nullptr);
  EXPECT_NE(r.find(check_code::kNetworkLoss), nullptr);
  EXPECT_EQ(
      preflight(load_scenario_string(scenario_text(""))).find(check_code::kNetworkTimeVarying),
      nullptr);
  const Scenario all_lost =
      load_scenario_string(scenario_text("  network: {loss: {model: bernoulli, p: 1}}\n"));
  const Finding* nothing = preflight(all_lost).find(check_code::kNetworkDeliversNothing);
  ASSERT_NE(nothing, nullptr);
  EXPECT_EQ(nothing->severity, Severity::Error);
  EXPECT_NE(preflight(s, true).find(check_code::kNetworkRealtime), nullptr);
}

}  // namespace
}  // namespace consensus
