#include "consensus/dds/domain.hpp"

#include "check.hpp"

namespace consensus::dds {

namespace {
Handle create_domain(std::uint32_t domain_id, const std::string& xml_config) {
  // An empty string would silently mean "Cyclone defaults" (default interface, multicast).
  if (xml_config.empty()) throw Error(DDS_RETCODE_BAD_PARAMETER, "dds_create_domain: empty config");
  return detail::check(dds_create_domain(domain_id, xml_config.c_str()),
                       "dds_create_domain(" + std::to_string(domain_id) + ")");
}

Handle create_participant(const Domain& domain) {
  // Without a live Domain, dds_create_participant would create the domain implicitly from
  // CYCLONEDDS_URI or the defaults: refuse instead.
  if (!domain) throw Error(DDS_RETCODE_PRECONDITION_NOT_MET, "dds_create_participant: no domain");
  return detail::check(dds_create_participant(domain.id(), nullptr, nullptr),
                       "dds_create_participant(" + std::to_string(domain.id()) + ")");
}
}  // namespace

Domain::Domain(std::uint32_t domain_id, const std::string& xml_config)
    : Entity(create_domain(domain_id, xml_config)), id_(domain_id) {}

Participant::Participant(const Domain& domain)
    : Entity(create_participant(domain)), domain_id_(domain.id()) {}

}  // namespace consensus::dds
