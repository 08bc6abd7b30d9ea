#include "consensus/dds/waitset.hpp"

#include <algorithm>

#include "check.hpp"

namespace consensus::dds {

ReadCondition::ReadCondition(const detail::ReaderBase& reader)
    : Entity(detail::check(dds_create_readcondition(reader.handle(), DDS_ANY_STATE),
                           "dds_create_readcondition")) {}

GuardCondition::GuardCondition(const Participant& participant)
    : Entity(detail::check(dds_create_guardcondition(participant.handle()),
                           "dds_create_guardcondition")) {}

void GuardCondition::set() {
  detail::check(dds_set_guardcondition(handle(), true), "dds_set_guardcondition");
}

bool GuardCondition::take() {
  bool was_set = false;
  detail::check(dds_take_guardcondition(handle(), &was_set), "dds_take_guardcondition");
  return was_set;
}

WaitSet::WaitSet(const Participant& scope)
    : Entity(detail::check(dds_create_waitset(scope.handle()), "dds_create_waitset")) {}

WaitSet::WaitSet(const Domain& scope)
    : Entity(detail::check(dds_create_waitset(scope.handle()), "dds_create_waitset")) {}

void WaitSet::attach(const Entity& entity, std::intptr_t token) {
  detail::check(dds_waitset_attach(handle(), entity.handle(), token), "dds_waitset_attach");
  ++attached_;
}

void WaitSet::detach(const Entity& entity) {
  detail::check(dds_waitset_detach(handle(), entity.handle()), "dds_waitset_detach");
  --attached_;
}

bool WaitSet::wait(std::chrono::nanoseconds timeout) {
  return detail::check(dds_waitset_wait(handle(), nullptr, 0, detail::to_duration(timeout)),
                       "dds_waitset_wait") > 0;
}

bool WaitSet::wait(std::chrono::nanoseconds timeout, std::vector<std::intptr_t>& triggered) {
  std::vector<dds_attach_t> xs(std::max<std::size_t>(attached_, 1));
  const dds_return_t n =
      detail::check(dds_waitset_wait(handle(), xs.data(), xs.size(), detail::to_duration(timeout)),
                    "dds_waitset_wait");
  // n counts all triggered entities, possibly more than fit (cannot happen: xs >= attached).
  xs.resize(std::min(xs.size(), static_cast<std::size_t>(n)));
  triggered.assign(xs.begin(), xs.end());
  return n > 0;
}

bool WaitSet::wait_until(std::chrono::steady_clock::time_point deadline) {
  return wait(deadline - std::chrono::steady_clock::now());
}

bool WaitSet::wait_until(std::chrono::steady_clock::time_point deadline,
                         std::vector<std::intptr_t>& triggered) {
  return wait(deadline - std::chrono::steady_clock::now(), triggered);
}

}  // namespace consensus::dds
