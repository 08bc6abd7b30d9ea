#include "consensus/run/connection.hpp"

#include <string>

#include "consensus/scenario/scenario.hpp"

using consensus::scenario::Scenario;
using consensus::scenario::scenario_hash;

namespace consensus::run {

std::uint64_t resolve_run_id(const Connection& connection, const Scenario& scenario) {
  if (connection.run_id != 0) return connection.run_id;
  const std::uint64_t hash = std::stoull(scenario_hash(scenario), nullptr, 16);
  return hash == 0 ? 1 : hash;
}

}  // namespace consensus::run
