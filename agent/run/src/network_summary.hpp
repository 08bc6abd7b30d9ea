#pragma once
// summary.json's `edges` (docs/networks.md): the robots' in-edge figures in (to, from) order.
#include <nlohmann/json.hpp>
#include <string>

#include "consensus/scenario/scenario.hpp"

namespace consensus::run {

nlohmann::json edge_summary(const std::string& dir, const scenario::Scenario& scenario);

}  // namespace consensus::run
