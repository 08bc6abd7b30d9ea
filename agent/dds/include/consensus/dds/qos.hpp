#pragma once
// Every QoS of the project is built here, in named profiles (qos.cpp explains each setting).
// Writers and readers of one topic must use the same profile: reliability, durability and
// liveliness are request/offer policies, and a mismatch silently prevents matching (see
// requested_incompatible_qos in status.hpp).
#include <chrono>
#include <cstdint>

#include "consensus/dds/entity.hpp"

namespace consensus::dds {

/// Owns a dds_qos_t. Copyable (deep copy) and movable.
class Qos {
 public:
  Qos();  // empty: every policy at its Cyclone default
  ~Qos();
  Qos(const Qos& other);
  Qos& operator=(const Qos& other);
  Qos(Qos&& other) noexcept;
  Qos& operator=(Qos&& other) noexcept;

  const dds_qos* get() const noexcept { return qos_; }
  dds_qos* get() noexcept { return qos_; }

 private:
  dds_qos* qos_;
};

namespace qos {

using Duration = std::chrono::nanoseconds;

/// Writer liveliness lease: a crashed writer is reported (LIVELINESS_CHANGED) after about this
/// long, well before the participant lease of the config (1 s by default) expires.
inline constexpr Duration kDefaultLivelinessLease = std::chrono::milliseconds(500);
/// How long a reliable write may block on a full history before it fails with kTimeout.
inline constexpr Duration kDefaultMaxBlocking = std::chrono::seconds(1);

// Both sample profiles are VOLATILE: a sample reaches only readers its writer has already
// matched, so check wait_for_publication_matched (the Ready handshake) before the first write.

/// Grid samples, reliable KEEP_LAST(depth) per robot, volatile. Only the last `depth` samples
/// per robot are guaranteed (older unread ones are overwritten): use it where losing old
/// samples is acceptable (monitors), not for agents that need every step.
Qos sample_stream(std::int32_t depth, Duration liveliness_lease = kDefaultLivelinessLease);

/// Grid samples, reliable KEEP_ALL, bounded to `max_samples_per_instance` per robot, volatile.
/// Never loses a sample: a full reader history makes the writer block (up to `max_blocking`,
/// then write throws Error kTimeout), which is the back pressure the agents need. Size the
/// bound from the grant window plus the largest delay (in steps). Do not write from a listener
/// callback with this profile (the notes record a deadlock): use the writer profile below.
Qos sample_stream_lossless(std::int32_t max_samples_per_instance,
                           Duration liveliness_lease = kDefaultLivelinessLease,
                           Duration max_blocking = kDefaultMaxBlocking);

/// The writer side of sample_stream_lossless for writers used from a receive thread (see
/// DataAvailableListener): the same reliability, liveliness and durability (so it matches those
/// readers), but no per-instance limit, so a write never waits for acknowledgements the busy
/// receive thread would have to process. The readers' bound still applies (a full reader
/// refuses samples and the writer retransmits them); what the writer holds unacknowledged must
/// be bounded by the application (the agents' grant window) and stay below the config's
/// writer-history watermark (NetworkConfig::writer_history_watermark).
Qos sample_stream_lossless_writer(Duration liveliness_lease = kDefaultLivelinessLease,
                                  Duration max_blocking = kDefaultMaxBlocking);

/// Clock protocol (Hello, Grant, Progress, Stop): reliable, transient-local, KEEP_LAST(1) per
/// instance, so a late reader still gets the latest message of each robot (or the latest
/// grant / stop).
Qos control(Duration liveliness_lease = kDefaultLivelinessLease);

}  // namespace qos
}  // namespace consensus::dds
