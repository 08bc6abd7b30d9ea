// The QoS profiles of the project, and why each setting is what it is.
#include "consensus/dds/qos.hpp"

#include <stdexcept>
#include <string>
#include <utility>

#include "check.hpp"

namespace consensus::dds {

Qos::Qos() : qos_(dds_create_qos()) {}
Qos::~Qos() {
  if (qos_ != nullptr) dds_delete_qos(qos_);
}
Qos::Qos(const Qos& other) : qos_(dds_create_qos()) {
  detail::check(dds_copy_qos(qos_, other.qos_), "dds_copy_qos");
}
Qos& Qos::operator=(const Qos& other) {
  if (this != &other) detail::check(dds_copy_qos(qos_, other.qos_), "dds_copy_qos");
  return *this;
}
// A moved-from Qos holds a fresh empty qos, so get() is never null.
Qos::Qos(Qos&& other) noexcept : qos_(std::exchange(other.qos_, dds_create_qos())) {}
Qos& Qos::operator=(Qos&& other) noexcept {
  std::swap(qos_, other.qos_);
  return *this;
}

namespace qos {
namespace {

void require_positive(std::int64_t value, const char* what) {
  if (value <= 0) throw std::invalid_argument(std::string("qos: ") + what + " must be > 0");
}

// Common to every profile.
// - RELIABLE: the method needs every sample and every control message; best effort would
//   turn a dropped UDP datagram into a wrong result or a stall.
// - Liveliness AUTOMATIC: Cyclone asserts it for us while the process lives. With a finite
//   lease a crashed (kill -9) or hung peer is reported by LIVELINESS_CHANGED after about one
//   lease instead of after the participant lease; the default is infinite (kDefaultLivelinessLease
//   says why). Lease is request/offer matched: all endpoints of a topic must use the same value
//   (offered <= requested).
Qos base(Duration liveliness_lease, Duration max_blocking) {
  require_positive(liveliness_lease.count(), "liveliness lease");
  if (max_blocking.count() < 0) throw std::invalid_argument("qos: max blocking time must be >= 0");
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, detail::to_duration(max_blocking));
  dds_qset_liveliness(q.get(), DDS_LIVELINESS_AUTOMATIC, detail::to_duration(liveliness_lease));
  // Samples of one writer are delivered in write order (the default, stated for clarity):
  // agents rely on seeing step k before step k+1 from each neighbour.
  dds_qset_destination_order(q.get(), DDS_DESTINATIONORDER_BY_RECEPTION_TIMESTAMP);
  return q;
}

}  // namespace

Qos sample_stream_lossless(std::int32_t max_samples_per_instance, Duration liveliness_lease,
                           Duration max_blocking) {
  require_positive(max_samples_per_instance, "max samples per instance");
  Qos q = base(liveliness_lease, max_blocking);
  // KEEP_ALL: nothing is overwritten. The per-robot resource limit bounds memory: when a
  // reader's history is full it refuses further samples, the writer keeps them unacknowledged
  // and retransmits, and once the writer's own history is full dds_write blocks for at most
  // max_blocking (then kTimeout). This is lossless back pressure instead of silent loss.
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_resource_limits(q.get(), DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                           max_samples_per_instance);
  // VOLATILE: old grid samples are worthless to a late joiner. Consequence: a writer must have
  // matched its readers before the first write (the Hello/Ready handshake ensures it). With
  // KEEP_ALL, transient-local would also keep every sample ever written for late joiners
  // (unbounded, or blocking).
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  return q;
}

Qos sample_stream_lossless_writer(Duration liveliness_lease) {
  // Max blocking time 0: with unacknowledged data above the watermark, dds_write fails at once
  // with kTimeout (nothing is sent) instead of waiting for acks.
  Qos q = base(liveliness_lease, Duration::zero());
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_resource_limits(q.get(), DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                           DDS_LENGTH_UNLIMITED);
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  return q;
}

Qos control(Duration liveliness_lease) {
  Qos q = base(liveliness_lease, kDefaultMaxBlocking);
  // KEEP_LAST(1) per instance: Hello and Progress are keyed by robot (latest state of each
  // robot), Grant and Stop are keyless and only their latest value matters (grants grow).
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  // TRANSIENT_LOCAL: the writer keeps that latest value and hands it to readers that match
  // later, so start-up order of clock and agents does not matter (the reader must request
  // transient-local too, which using this same profile does).
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  return q;
}

Qos in_partitions(Qos q, const std::vector<std::string>& partitions) {
  std::vector<const char*> names;
  for (const std::string& p : partitions) names.push_back(p.c_str());
  dds_qset_partition(q.get(), std::uint32_t(names.size()), names.data());
  return q;
}

}  // namespace qos
}  // namespace consensus::dds
