#include <algorithm>
#include <limits>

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

std::int32_t sample_batch(const Scenario& scenario, int id) {
  const std::vector<int> component = scenario.graph().strong_components();
  const int self = component[std::size_t(scenario.robot_index(id))];
  std::int64_t batch = kMaxSampleBatch;
  for (const EdgeSpec& edge : scenario.edges)
    if (edge.from == id && component[std::size_t(scenario.robot_index(edge.to))] == self)
      batch = std::min(batch, edge.delay_steps);
  return std::int32_t(std::max<std::int64_t>(batch, 1));
}

std::uint64_t resolve_run_id(const Connection& connection, const Scenario& scenario) {
  if (connection.run_id != 0) return connection.run_id;
  const std::uint64_t hash = std::stoull(scenario_hash(scenario), nullptr, 16);
  return hash == 0 ? 1 : hash;
}

}  // namespace consensus::runtime
