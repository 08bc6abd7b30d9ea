#include "consensus/dds/status.hpp"

#include <thread>

#include "check.hpp"

namespace consensus::dds {

namespace {
template <class S>
MatchedStatus to_matched(const S& s) {
  return {s.total_count, s.total_count_change, s.current_count, s.current_count_change};
}
template <class S>
IncompatibleQosStatus to_incompatible(const S& s) {
  return {s.total_count, s.total_count_change, s.last_policy_id};
}

// Polling instead of a waitset on the status condition: it does not change the entity's
// status mask, which the caller may have set for its own waitset. 2 ms is far below the
// discovery times (tens of ms) it waits for.
template <class Pred>
bool poll_until(Pred done, std::chrono::nanoseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (done()) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}
}  // namespace

MatchedStatus publication_matched(const detail::WriterBase& writer) {
  dds_publication_matched_status_t s;
  detail::check(dds_get_publication_matched_status(writer.handle(), &s),
                "dds_get_publication_matched_status");
  return to_matched(s);
}

MatchedStatus subscription_matched(const detail::ReaderBase& reader) {
  dds_subscription_matched_status_t s;
  detail::check(dds_get_subscription_matched_status(reader.handle(), &s),
                "dds_get_subscription_matched_status");
  return to_matched(s);
}

LivelinessChangedStatus liveliness_changed(const detail::ReaderBase& reader) {
  dds_liveliness_changed_status_t s;
  detail::check(dds_get_liveliness_changed_status(reader.handle(), &s),
                "dds_get_liveliness_changed_status");
  return {s.alive_count, s.not_alive_count, s.alive_count_change, s.not_alive_count_change};
}

IncompatibleQosStatus offered_incompatible_qos(const detail::WriterBase& writer) {
  dds_offered_incompatible_qos_status_t s;
  detail::check(dds_get_offered_incompatible_qos_status(writer.handle(), &s),
                "dds_get_offered_incompatible_qos_status");
  return to_incompatible(s);
}

IncompatibleQosStatus requested_incompatible_qos(const detail::ReaderBase& reader) {
  dds_requested_incompatible_qos_status_t s;
  detail::check(dds_get_requested_incompatible_qos_status(reader.handle(), &s),
                "dds_get_requested_incompatible_qos_status");
  return to_incompatible(s);
}

SampleLostStatus sample_lost(const detail::ReaderBase& reader) {
  dds_sample_lost_status_t s;
  detail::check(dds_get_sample_lost_status(reader.handle(), &s), "dds_get_sample_lost_status");
  return {s.total_count, s.total_count_change};
}

bool wait_for_publication_matched(const detail::WriterBase& writer, std::uint32_t min_count,
                                  std::chrono::nanoseconds timeout) {
  return poll_until([&] { return publication_matched(writer).current_count >= min_count; },
                    timeout);
}

bool wait_for_subscription_matched(const detail::ReaderBase& reader, std::uint32_t min_count,
                                   std::chrono::nanoseconds timeout) {
  return poll_until([&] { return subscription_matched(reader).current_count >= min_count; },
                    timeout);
}

bool wait_for_acks(const detail::WriterBase& writer, std::chrono::nanoseconds timeout) {
  const dds_return_t rc = dds_wait_for_acks(writer.handle(), detail::to_duration(timeout));
  if (rc == DDS_RETCODE_TIMEOUT) return false;
  detail::check(rc, "dds_wait_for_acks");
  return true;
}

}  // namespace consensus::dds
