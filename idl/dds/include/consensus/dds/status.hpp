#pragma once
// Status queries and bounded waits on them. Reading a status resets its *_change counters and
// its trigger, as in the C API.
#include <chrono>
#include <cstdint>

#include "consensus/dds/topic.hpp"

namespace consensus::dds {

struct MatchedStatus {
  std::uint32_t total_count = 0;  // ever matched
  std::int32_t total_count_change = 0;
  std::uint32_t current_count = 0;  // matched now
  std::int32_t current_count_change = 0;
};

struct LivelinessChangedStatus {
  std::uint32_t alive_count = 0;      // writers currently alive
  std::uint32_t not_alive_count = 0;  // writers whose liveliness lease expired
  std::int32_t alive_count_change = 0;
  std::int32_t not_alive_count_change = 0;
};

struct IncompatibleQosStatus {
  std::uint32_t total_count = 0;
  std::int32_t total_count_change = 0;
  std::uint32_t last_policy_id = 0;  // DDS_*_QOS_POLICY_ID of the last mismatch
};

struct SampleLostStatus {
  std::uint32_t total_count = 0;
  std::int32_t total_count_change = 0;
};

MatchedStatus publication_matched(const detail::WriterBase& writer);
MatchedStatus subscription_matched(const detail::ReaderBase& reader);
LivelinessChangedStatus liveliness_changed(const detail::ReaderBase& reader);
IncompatibleQosStatus offered_incompatible_qos(const detail::WriterBase& writer);
IncompatibleQosStatus requested_incompatible_qos(const detail::ReaderBase& reader);
SampleLostStatus sample_lost(const detail::ReaderBase& reader);

/// Polls until the writer matches at least `min_count` readers; false on timeout.
bool wait_for_publication_matched(const detail::WriterBase& writer, std::uint32_t min_count,
                                  std::chrono::nanoseconds timeout);
/// Polls until the reader matches at least `min_count` writers; false on timeout.
bool wait_for_subscription_matched(const detail::ReaderBase& reader, std::uint32_t min_count,
                                   std::chrono::nanoseconds timeout);

/// dds_wait_for_acks: true once every matched reliable reader acknowledged everything written,
/// false on timeout. Call it before a writer is deleted at the end of a run, or the last
/// samples may never reach slow readers.
bool wait_for_acks(const detail::WriterBase& writer, std::chrono::nanoseconds timeout);

}  // namespace consensus::dds
