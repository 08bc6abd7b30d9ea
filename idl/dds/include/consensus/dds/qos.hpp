#pragma once
// Every QoS of the project is built here, in named profiles (qos.cpp explains each setting).
// Writers and readers of one topic must use the same profile: reliability, durability and
// liveliness are request/offer policies, and a mismatch silently prevents matching (see
// requested_incompatible_qos in status.hpp).
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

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

/// Writer liveliness lease of the profiles: infinite (Cyclone's own default). The processes do
/// not read LIVELINESS_CHANGED: a peer that dies is seen when its participant lease (the
/// config's) expires and its endpoints unmatch. A finite lease makes every participant send
/// liveliness messages (Cyclone's participant messages) to each peer several times a second:
/// with 500 ms, a 64-robot run made 17 % more context switches and used about 12 % more CPU
/// (docs/scaling.md). Pass a finite lease to a profile to get LIVELINESS_CHANGED after about
/// that long.
inline constexpr Duration kDefaultLivelinessLease = Duration::max();
/// How long a reliable write may block on a full history before it fails with kTimeout.
inline constexpr Duration kDefaultMaxBlocking = std::chrono::seconds(1);

// The sample profiles are VOLATILE: a sample reaches only readers its writer has already
// matched, so check wait_for_publication_matched (the Ready handshake) before the first write.

/// Grid samples, reliable KEEP_ALL, bounded to `max_samples_per_instance` per robot, volatile.
/// Never loses a sample: a full reader history makes the writer block (up to `max_blocking`,
/// then write throws Error kTimeout), which is the back pressure the agents need. Size the
/// bound from the grant window plus the largest delay (in steps). Do not write from a listener
/// callback with this profile (the writer blocks on acks that the same receive thread must process:
/// a deadlock): use the writer profile below.
Qos sample_stream_lossless(std::int32_t max_samples_per_instance,
                           Duration liveliness_lease = kDefaultLivelinessLease,
                           Duration max_blocking = kDefaultMaxBlocking);

/// The writer side of sample_stream_lossless for writers used from a receive thread (see
/// DataAvailableListener): the same reliability, liveliness and durability (so it matches those
/// readers), but a write never waits. Cyclone makes a reliable writer wait for acks once its
/// unacknowledged data exceed the config's watermark (NetworkConfig::writer_history_watermark),
/// and in a receive thread those acks could only be processed after the wait: here such a
/// write fails at once with Error kTimeout and sends nothing, so the caller can keep the sample,
/// wait for acks elsewhere (wait_for_acks) and write it again. No per-instance limit either, so
/// the watermark is the only bound; the readers keep theirs (a full reader refuses samples and
/// the writer retransmits them).
Qos sample_stream_lossless_writer(Duration liveliness_lease = kDefaultLivelinessLease);

/// Clock protocol (Hello, Grant, Progress, Stop): reliable, transient-local, KEEP_LAST(1) per
/// instance, so a late reader still gets the latest message of each robot (or the latest
/// grant / stop).
Qos control(Duration liveliness_lease = kDefaultLivelinessLease);

/// `q` with the partition policy set to `partitions` (exact names, no wildcards): a writer
/// writes into all of them, a reader reads from all of them. For a writer or reader created on
/// the participant it becomes the policy of its implicit publisher / subscriber.
Qos in_partitions(Qos q, const std::vector<std::string>& partitions);

}  // namespace qos
}  // namespace consensus::dds
