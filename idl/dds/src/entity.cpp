#include "consensus/dds/entity.hpp"

#include <type_traits>
#include <utility>

#include "check.hpp"

namespace consensus::dds {

static_assert(std::is_same_v<Handle, dds_entity_t>, "Handle must be dds_entity_t");
static_assert(std::is_same_v<dds_qos, dds_qos_t>);
static_assert(status::kInconsistentTopic == DDS_INCONSISTENT_TOPIC_STATUS);
static_assert(status::kOfferedDeadlineMissed == DDS_OFFERED_DEADLINE_MISSED_STATUS);
static_assert(status::kRequestedDeadlineMissed == DDS_REQUESTED_DEADLINE_MISSED_STATUS);
static_assert(status::kOfferedIncompatibleQos == DDS_OFFERED_INCOMPATIBLE_QOS_STATUS);
static_assert(status::kRequestedIncompatibleQos == DDS_REQUESTED_INCOMPATIBLE_QOS_STATUS);
static_assert(status::kSampleLost == DDS_SAMPLE_LOST_STATUS);
static_assert(status::kSampleRejected == DDS_SAMPLE_REJECTED_STATUS);
static_assert(status::kDataOnReaders == DDS_DATA_ON_READERS_STATUS);
static_assert(status::kDataAvailable == DDS_DATA_AVAILABLE_STATUS);
static_assert(status::kLivelinessLost == DDS_LIVELINESS_LOST_STATUS);
static_assert(status::kLivelinessChanged == DDS_LIVELINESS_CHANGED_STATUS);
static_assert(status::kPublicationMatched == DDS_PUBLICATION_MATCHED_STATUS);
static_assert(status::kSubscriptionMatched == DDS_SUBSCRIPTION_MATCHED_STATUS);

Entity::~Entity() { reset(); }

Entity::Entity(Entity&& other) noexcept : handle_(std::exchange(other.handle_, 0)) {}

Entity& Entity::operator=(Entity&& other) noexcept {
  if (this != &other) {
    reset();
    handle_ = std::exchange(other.handle_, 0);
  }
  return *this;
}

void Entity::reset() noexcept {
  // A parent deleted first already took this entity with it; that error is expected.
  if (handle_ > 0) (void)dds_delete(handle_);
  handle_ = 0;
}

void Entity::set_status_mask(std::uint32_t mask) {
  detail::check(dds_set_status_mask(handle_, mask), "dds_set_status_mask");
}

}  // namespace consensus::dds
