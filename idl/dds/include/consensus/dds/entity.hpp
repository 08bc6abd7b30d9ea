#pragma once
// Ownership of Cyclone entity handles. Public headers of this library never include dds.h: a
// handle is the int32 that dds_entity_t is (checked in entity.cpp), and the C structs are only
// forward-declared.
#include <cstdint>

struct dds_qos;               // dds_qos_t
struct dds_topic_descriptor;  // dds_topic_descriptor_t, defined by the generated wire header

namespace consensus::dds {

/// A Cyclone entity handle (dds_entity_t). Valid handles are > 0.
using Handle = std::int32_t;

/// Status bits (DDS_*_STATUS) for Entity::set_status_mask, i.e. which status changes make an
/// entity trigger the waitsets it is attached to.
namespace status {
inline constexpr std::uint32_t kInconsistentTopic = 1u << 0;
inline constexpr std::uint32_t kOfferedDeadlineMissed = 1u << 1;
inline constexpr std::uint32_t kRequestedDeadlineMissed = 1u << 2;
inline constexpr std::uint32_t kOfferedIncompatibleQos = 1u << 3;
inline constexpr std::uint32_t kRequestedIncompatibleQos = 1u << 4;
inline constexpr std::uint32_t kSampleLost = 1u << 5;
inline constexpr std::uint32_t kSampleRejected = 1u << 6;
inline constexpr std::uint32_t kDataOnReaders = 1u << 7;
inline constexpr std::uint32_t kDataAvailable = 1u << 8;
inline constexpr std::uint32_t kLivelinessLost = 1u << 9;
inline constexpr std::uint32_t kLivelinessChanged = 1u << 10;
inline constexpr std::uint32_t kPublicationMatched = 1u << 11;
inline constexpr std::uint32_t kSubscriptionMatched = 1u << 12;
}  // namespace status

/// Owns one Cyclone entity and deletes it (with all its children) on destruction. Move-only.
/// Deleting a parent (domain, participant, reader) also deletes its children in Cyclone; the
/// child's later dds_delete then fails harmlessly, so any destruction order is safe.
class Entity {
 public:
  Entity() noexcept = default;
  explicit Entity(Handle handle) noexcept : handle_(handle) {}
  ~Entity();
  Entity(Entity&& other) noexcept;
  Entity& operator=(Entity&& other) noexcept;
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;

  Handle handle() const noexcept { return handle_; }
  explicit operator bool() const noexcept { return handle_ > 0; }
  /// Deletes the entity now (errors ignored, as in the destructor).
  void reset() noexcept;
  /// Sets which status changes (status::k*) trigger waitsets this entity is attached to.
  void set_status_mask(std::uint32_t mask);

 private:
  Handle handle_ = 0;
};

}  // namespace consensus::dds
