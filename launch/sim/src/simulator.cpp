#include "consensus/sim/simulator.hpp"

#include <filesystem>
#include <memory>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/method/agent_pair.hpp"
#include "consensus/method/robot_backends.hpp"
#include "consensus/run/network_output.hpp"
#include "consensus/run/run_output.hpp"

using consensus::method::Agent;
using consensus::method::AgentPair;
using consensus::method::AgentRecord;
using consensus::method::ControlMode;
using consensus::method::make_simulated_robot;
using consensus::method::NumericalFailure;
using consensus::method::RobotFailure;
using consensus::method::RobotSetup;
using consensus::method::Sample;
using consensus::run::is_output_step;
using consensus::run::NetworkTraceWriter;
using consensus::run::robot_csv_name;
using consensus::run::robot_network_trace_name;
using consensus::run::RobotCsvWriter;
using consensus::run::write_edge_usage;
using consensus::run::write_robot_metrics;
using consensus::scenario::EdgeSpec;
using consensus::scenario::resolve_robots;
using consensus::scenario::Scenario;

namespace consensus::sim {

SimulationOutcome simulate(const Scenario& scenario, const std::string& dir,
                           const std::function<void(std::int64_t)>& progress,
                           std::int64_t progress_every,
                           const std::function<void(int, std::string_view)>& on_row,
                           const EdgeRowCallback& on_edges) {
  const std::size_t count = scenario.robots.size();
  std::vector<std::unique_ptr<Agent>> agents;
  std::vector<std::unique_ptr<RobotCsvWriter>> writers;
  std::vector<std::unique_ptr<NetworkTraceWriter>> traces;  // output.network_trace
  std::vector<std::vector<std::size_t>> receivers(count);   // out-neighbours of each robot
  const std::vector<RobotSetup> setups = resolve_robots(scenario);
  for (const RobotSetup& robot : setups) {
    if (robot.control.mode == ControlMode::Sampled)
      agents.push_back(std::make_unique<Agent>(robot, make_simulated_robot(robot)));
    else
      agents.push_back(std::make_unique<Agent>(robot));
    writers.push_back(std::make_unique<RobotCsvWriter>(
        (std::filesystem::path(dir) / robot_csv_name(robot.id)).string(), robot));
    if (scenario.output.network_trace && !robot.in_edges.empty())
      traces.push_back(std::make_unique<NetworkTraceWriter>(
          (std::filesystem::path(dir) / robot_network_trace_name(robot.id)).string(), robot));
    else
      traces.emplace_back();
  }
  for (const EdgeSpec& edge : scenario.edges)
    receivers[std::size_t(scenario.robot_index(edge.from))].push_back(
        std::size_t(scenario.robot_index(edge.to)));

  std::vector<bool> lost;
  auto report_edges = [&](std::size_t i, std::int64_t step) {
    if (!on_edges) return;
    const Agent& agent = *agents[i];
    lost.assign(setups[i].in_edges.size(), false);
    for (std::size_t j = 0; j < lost.size(); ++j) lost[j] = agent.due_lost(j);
    on_edges(setups[i], step, agent.used_samples(), lost);
  };

  Sample sample;  // robot to robot in memory: only what the delay queues read (no qdot_r)
  auto publish_all = [&] {
    for (std::size_t i = 0; i < count; ++i) {
      agents[i]->state_sample_into(sample);
      for (std::size_t r : receivers[i]) agents[r]->receive(sample);
    }
  };

  // Neighbouring robots that can be stepped as a pair share one lane kernel (AgentPair):
  // pair_of[i] is the pair robot i leads, or null.
  std::vector<std::unique_ptr<AgentPair>> pair_of(count);
  for (std::size_t i = 0; i + 1 < count; ++i)
    if (AgentPair::can_pair(*agents[i], *agents[i + 1])) {
      pair_of[i] = std::make_unique<AgentPair>(*agents[i], *agents[i + 1]);
      ++i;
    }

  SimulationOutcome outcome;
  publish_all();  // sample 0
  try {
    for (std::int64_t k = 0; k < scenario.steps; ++k) {
      // Every agent steps from t_k here (records of step k): one test (a division) per step.
      const bool output = is_output_step(scenario, k);
      const auto take = [&](std::size_t i, const AgentRecord& record) {
        if (output) {
          writers[i]->write(record);
          if (on_row) on_row(setups[i].id, writers[i]->last_row());
          report_edges(i, record.step);
        }
        if (traces[i]) traces[i]->write(record.step, *agents[i]);
      };
      for (std::size_t i = 0; i < count; ++i) {
        if (AgentPair* pair = pair_of[i].get()) {
          // Each robot of the pair takes its step, and has its rows written, in robot order.
          pair->compute();
          take(i, pair->take_step(0));
          ++i;
          take(i, pair->take_step(1));
        } else {
          take(i, agents[i]->step());
        }
      }
      publish_all();
      outcome.steps_done = k + 1;
      if (progress && outcome.steps_done % progress_every == 0) progress(outcome.steps_done);
    }
    for (std::size_t i = 0; i < count; ++i) {
      writers[i]->write(agents[i]->record());
      if (on_row) on_row(setups[i].id, writers[i]->last_row());
      report_edges(i, agents[i]->step_index());
      if (traces[i]) traces[i]->write(agents[i]->step_index(), *agents[i]);
    }
  } catch (const NumericalFailure& failure) {
    outcome.failure = failure.what();
  } catch (const RobotFailure& failure) {
    outcome.failure = failure.what();
  }
  for (std::size_t i = 0; i < count; ++i) {
    writers[i]->close();
    if (traces[i]) traces[i]->close();
    write_edge_usage(dir, setups[i], agents[i]->edge_usage());
    write_robot_metrics(dir, setups[i], agents[i]->metrics(), agents[i]->step_index(),
                        outcome.failure);
  }
  return outcome;
}

}  // namespace consensus::sim
