#pragma once
// Waiting with deadlines. Every wait takes a timeout: nothing in the project blocks forever on
// DDS, so a lost peer shows up as a timeout the caller can report.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "consensus/dds/domain.hpp"
#include "consensus/dds/entity.hpp"
#include "consensus/dds/topic.hpp"

namespace consensus::dds {

/// Triggers while the reader holds any sample (read or not, any instance state). Unlike the
/// DATA_AVAILABLE status it stays triggered when a take leaves samples behind.
class ReadCondition : public Entity {
 public:
  explicit ReadCondition(const detail::ReaderBase& reader);
};

/// Manually triggered condition, e.g. to wake a waiting thread for shutdown.
class GuardCondition : public Entity {
 public:
  explicit GuardCondition(const Participant& participant);
  /// Triggers attached waitsets until take() clears it.
  void set();
  /// Returns whether it was set, and clears it.
  bool take();
};

class WaitSet : public Entity {
 public:
  /// A waitset can only attach entities of its scope (Cyclone: the entity must be a descendant
  /// of the waitset's parent): the participant, or the whole domain.
  explicit WaitSet(const Participant& scope);
  explicit WaitSet(const Domain& scope);

  /// Attaches a condition or an entity (whose status mask says what triggers it); `token` is
  /// what wait() reports for it.
  void attach(const Entity& entity, std::intptr_t token);
  void detach(const Entity& entity);

  /// Waits at most `timeout` (negative counts as zero). Returns true if something attached is
  /// triggered, false on timeout.
  bool wait(std::chrono::nanoseconds timeout);
  /// As wait(timeout), and fills `triggered` with the tokens of the triggered entities.
  bool wait(std::chrono::nanoseconds timeout, std::vector<std::intptr_t>& triggered);
  bool wait_until(std::chrono::steady_clock::time_point deadline);
  bool wait_until(std::chrono::steady_clock::time_point deadline,
                  std::vector<std::intptr_t>& triggered);

 private:
  std::size_t attached_ = 0;
};

}  // namespace consensus::dds
