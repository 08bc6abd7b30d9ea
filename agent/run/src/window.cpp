#include "consensus/run/window.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <vector>

#include "consensus/scenario/scenario.hpp"

using consensus::scenario::EdgeSpec;
using consensus::scenario::Scenario;

namespace consensus::run {

using scenario::EdgeSpec;
using scenario::Scenario;

std::int64_t automatic_window(const Scenario& scenario) {
  std::int64_t smallest = std::numeric_limits<std::int64_t>::max();
  for (const EdgeSpec& edge : scenario.edges) smallest = std::min(smallest, edge.delay_steps);
  if (scenario.edges.empty()) smallest = kFlowControlFloor;
  return std::max(smallest, kFlowControlFloor);
}

std::int64_t resolve_window(const Scenario& scenario, std::int64_t requested) {
  return requested > 0 ? requested : automatic_window(scenario);
}

std::int32_t sample_history_limit(const Scenario& scenario, std::int64_t window) {
  std::int64_t largest_delay = 0;
  for (const EdgeSpec& edge : scenario.edges)
    largest_delay = std::max(largest_delay, edge.delay_steps);
  // A sender is at most about two windows ahead of any receiver; the delay adds the samples a
  // receiver must still hold. The slack absorbs the reports' granularity.
  const std::int64_t limit = 2 * window + largest_delay + 64;
  return std::int32_t(std::min<std::int64_t>(limit, 1 << 20));
}

std::vector<std::int32_t> sample_batches(const Scenario& scenario) {
  // The rule (proof at Stepper::advance): robot potentials phi with
  //   b = clamp(L + phi(to) - phi(from), 1, kMaxSampleBatch),  L = max(delay, 1),
  // where L + phi(to) - phi(from) >= 1 on every edge inside a component. Around any cycle the
  // phi terms cancel, so its batches add up to at most its lookahead and a wait can never close
  // into a cycle. The phi are chosen by a local search that lowers the messages per step,
  // sum 1/b, in integers only: every process computes the same batches, on any host.
  const std::size_t robots = scenario.robots.size();
  const std::vector<int> component = scenario.graph().strong_components();
  struct Inner {
    std::size_t edge, from, to;
    std::int64_t lookahead;
  };
  std::vector<Inner> inner;
  std::vector<std::vector<std::size_t>> incident(robots);  // indices into inner
  for (std::size_t e = 0; e < scenario.edges.size(); ++e) {
    const auto from = std::size_t(scenario.robot_index(scenario.edges[e].from));
    const auto to = std::size_t(scenario.robot_index(scenario.edges[e].to));
    if (component[from] != component[to]) continue;
    incident[from].push_back(inner.size());
    incident[to].push_back(inner.size());
    inner.push_back({e, from, to, std::max<std::int64_t>(scenario.edges[e].delay_steps, 1)});
  }
  std::vector<std::int64_t> phi(robots, 0);  // phi = 0 is feasible: b = L
  auto batch = [&](const Inner& e) { return e.lookahead + phi[e.to] - phi[e.from]; };
  // Messages per step on the edges of robot r, scaled to integers; -1 if a batch would be < 1.
  constexpr std::int64_t kScale = std::int64_t(1) << 24;
  auto cost_around = [&](std::size_t r) {
    std::int64_t cost = 0;
    for (std::size_t k : incident[r]) {
      const std::int64_t b = batch(inner[k]);
      if (b < 1) return std::int64_t(-1);
      cost += kScale / std::min<std::int64_t>(b, kMaxSampleBatch);
    }
    return cost;
  };
  // Moving one robot's phi changes only its own edges. 200 rounds are far more than the 40-60
  // that generated graphs of 64-128 robots need to settle; the bound keeps 1000 robots cheap.
  constexpr int kMaxRounds = 200;
  bool improved = true;
  for (int round = 0; improved && round < kMaxRounds; ++round) {
    improved = false;
    for (std::size_t r = 0; r < robots; ++r) {
      if (incident[r].empty()) continue;
      const std::int64_t before = cost_around(r);
      bool moved = false;
      for (std::int64_t step = 1; step <= kMaxSampleBatch / 2 && !moved; step *= 2)
        for (const std::int64_t move : {step, -step}) {
          phi[r] += move;
          const std::int64_t after = cost_around(r);
          if (after >= 0 && after < before) {
            moved = true;
            break;
          }
          phi[r] -= move;
        }
      improved = improved || moved;
    }
  }
  std::vector<std::int32_t> batches(scenario.edges.size(), kMaxSampleBatch);
  for (const Inner& e : inner)
    batches[e.edge] = std::int32_t(std::clamp<std::int64_t>(batch(e), 1, kMaxSampleBatch));
  return batches;
}

std::int32_t sample_batch(const Scenario& scenario, int from, int to) {
  const auto edge = std::find_if(scenario.edges.begin(), scenario.edges.end(),
                                 [&](const EdgeSpec& e) { return e.from == from && e.to == to; });
  if (edge == scenario.edges.end())
    throw std::invalid_argument("sample_batch: scenario '" + scenario.name + "' has no edge " +
                                std::to_string(from) + " -> " + std::to_string(to));
  return sample_batches(scenario)[std::size_t(edge - scenario.edges.begin())];
}

}  // namespace consensus::run
