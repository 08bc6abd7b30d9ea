#include <algorithm>
#include <limits>
#include <stdexcept>

#include "consensus/runtime/runtime.hpp"

namespace consensus::runtime {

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

std::int32_t sample_batch(const Scenario& scenario, int from, int to) {
  const auto edge = std::find_if(scenario.edges.begin(), scenario.edges.end(),
                                 [&](const EdgeSpec& e) { return e.from == from && e.to == to; });
  if (edge == scenario.edges.end())
    throw std::invalid_argument("sample_batch: scenario '" + scenario.name + "' has no edge " +
                                std::to_string(from) + " -> " + std::to_string(to));
  const std::vector<int> component = scenario.graph().strong_components();
  if (component[std::size_t(scenario.robot_index(from))] !=
      component[std::size_t(scenario.robot_index(to))])
    return kMaxSampleBatch;
  return std::int32_t(std::clamp<std::int64_t>(edge->delay_steps, 1, kMaxSampleBatch));
}

std::uint64_t resolve_run_id(const Connection& connection, const Scenario& scenario) {
  if (connection.run_id != 0) return connection.run_id;
  const std::uint64_t hash = std::stoull(scenario_hash(scenario), nullptr, 16);
  return hash == 0 ? 1 : hash;
}

}  // namespace consensus::runtime
