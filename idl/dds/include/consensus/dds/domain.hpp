#pragma once
// A Cyclone domain created from an explicit XML configuration, and participants in it.
#include <cstdint>
#include <string>

#include "consensus/dds/entity.hpp"
#include "consensus/dds/security.hpp"

namespace consensus::dds {

/// One domain instance of this process, configured from `xml_config` (see config.hpp) with
/// dds_create_domain. The environment (CYCLONEDDS_URI) is not consulted, so the process can
/// never fall back to the default interface or multicast. A domain id can exist once per
/// process (Error with retcode::kPreconditionNotMet otherwise); deleting the domain deletes
/// every entity in it, so keep it alive longer than its participants.
class Domain : public Entity {
 public:
  Domain(std::uint32_t domain_id, const std::string& xml_config);
  std::uint32_t id() const noexcept { return id_; }

 private:
  std::uint32_t id_;
};

/// A domain participant in an existing Domain (never an implicitly created default domain).
/// With `security`, the participant authenticates with those files through Cyclone's built-in
/// plugins (docs/security.md); anything missing or wrong throws: a secure participant is never
/// created unsecured.
class Participant : public Entity {
 public:
  explicit Participant(const Domain& domain, const SecurityFiles* security = nullptr);
  std::uint32_t domain_id() const noexcept { return domain_id_; }

 private:
  std::uint32_t domain_id_;
};

}  // namespace consensus::dds
