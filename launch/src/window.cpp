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

std::uint32_t writer_history_watermark(const Scenario& scenario, std::int64_t window) {
  // CDR size of one AgentSample: ~52 bytes of fixed fields, 24 per joint and step (q, vhat,
  // qdot_r); rounded up.
  constexpr std::int64_t kMessageBytes = 64, kBytesPerJointStep = 24;
  std::int64_t most = 0;
  for (const RobotSpec& robot : scenario.robots) {
    const std::int64_t batch = sample_batch(scenario, robot.id);
    const std::int64_t messages = (window + batch - 1) / batch + 1;
    most = std::max(most, window * kBytesPerJointStep * robot.dof() + messages * kMessageBytes);
  }
  const std::int64_t watermark = 2 * most + (64 << 10);
  return std::uint32_t(std::clamp<std::int64_t>(watermark, 128 << 10, std::int64_t(1) << 30));
}

std::uint64_t resolve_run_id(const Connection& connection, const Scenario& scenario) {
  if (connection.run_id != 0) return connection.run_id;
  const std::uint64_t hash = std::stoull(scenario_hash(scenario), nullptr, 16);
  return hash == 0 ? 1 : hash;
}

}  // namespace consensus::runtime
