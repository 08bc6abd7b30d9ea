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

 private:
  Handle handle_ = 0;
};

}  // namespace consensus::dds
