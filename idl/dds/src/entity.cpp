#include "consensus/dds/entity.hpp"

#include <type_traits>
#include <utility>

#include "check.hpp"

namespace consensus::dds {

static_assert(std::is_same_v<Handle, dds_entity_t>, "Handle must be dds_entity_t");
static_assert(std::is_same_v<dds_qos, dds_qos_t>);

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

}  // namespace consensus::dds
