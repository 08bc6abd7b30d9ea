#include "consensus/dds/wire.hpp"

#include <stdexcept>

namespace consensus::dds::wire {

void check_agent_sample(const AgentSample& m, std::size_t dof) {
  const std::string where = "malformed sample message from robot " + std::to_string(m.robot) +
                            " at step " + std::to_string(m.step);
  if (m.count < 1)
    throw std::invalid_argument(where + ": count " + std::to_string(m.count) + " (at least 1)");
  const std::uint64_t expected = std::uint64_t(m.count) * dof;
  for (const auto& [field, name] :
       {std::pair{&m.q, "q"}, std::pair{&m.vhat, "vhat"}, std::pair{&m.qdot_r, "qdot_r"}})
    if (field->_length != expected || (expected > 0 && field->_buffer == nullptr))
      throw std::invalid_argument(where + ": " + name + " holds " + std::to_string(field->_length) +
                                  " values, not count " + std::to_string(m.count) + " x dof " +
                                  std::to_string(dof) + " = " + std::to_string(expected));
}

}  // namespace consensus::dds::wire
