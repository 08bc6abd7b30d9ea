#include "consensus/dds/domain.hpp"

#include <filesystem>
#include <utility>

#include "check.hpp"

namespace consensus::dds {

namespace {
Handle create_domain(std::uint32_t domain_id, const std::string& xml_config) {
  // An empty string would silently mean "Cyclone defaults" (default interface, multicast).
  if (xml_config.empty()) throw Error(DDS_RETCODE_BAD_PARAMETER, "dds_create_domain: empty config");
  return detail::check(dds_create_domain(domain_id, xml_config.c_str()),
                       "dds_create_domain(" + std::to_string(domain_id) + ")");
}

/// The dds.sec.* properties of a secure participant: the plugins by full path, and its files.
struct SecurityQos {
  explicit SecurityQos(const SecurityFiles& files) : qos(dds_create_qos()) {
    const auto must_exist = [](const std::string& path, const char* what) {
      if (path.empty() || !std::filesystem::is_regular_file(path))
        throw Error(DDS_RETCODE_BAD_PARAMETER,
                    std::string("secure participant: no ") + what + " file '" + path + "'");
    };
    must_exist(files.ca_certificate, "CA certificate");
    must_exist(files.identity_certificate, "identity certificate");
    must_exist(files.private_key, "private key");
    must_exist(files.governance, "governance");
    must_exist(files.permissions, "permissions");
    for (const char* plugin : {"auth", "ac", "crypto"})
      must_exist(security_plugin(plugin), "DDS Security plugin");
    const auto file = [](const std::string& path) { return "file:" + path; };
    const std::pair<const char*, std::string> properties[] = {
        {"dds.sec.auth.library.path", security_plugin("auth")},
        {"dds.sec.auth.library.init", "init_authentication"},
        {"dds.sec.auth.library.finalize", "finalize_authentication"},
        {"dds.sec.access.library.path", security_plugin("ac")},
        {"dds.sec.access.library.init", "init_access_control"},
        {"dds.sec.access.library.finalize", "finalize_access_control"},
        {"dds.sec.crypto.library.path", security_plugin("crypto")},
        {"dds.sec.crypto.library.init", "init_crypto"},
        {"dds.sec.crypto.library.finalize", "finalize_crypto"},
        {"dds.sec.auth.identity_ca", file(files.ca_certificate)},
        {"dds.sec.auth.identity_certificate", file(files.identity_certificate)},
        {"dds.sec.auth.private_key", file(files.private_key)},
        {"dds.sec.access.permissions_ca", file(files.ca_certificate)},
        {"dds.sec.access.governance", file(files.governance)},
        {"dds.sec.access.permissions", file(files.permissions)},
    };
    for (const auto& [name, value] : properties) dds_qset_prop(qos, name, value.c_str());
  }
  ~SecurityQos() { dds_delete_qos(qos); }
  SecurityQos(const SecurityQos&) = delete;
  SecurityQos& operator=(const SecurityQos&) = delete;
  dds_qos_t* qos;
};

Handle create_participant(const Domain& domain, const SecurityFiles* security) {
  // Without a live Domain, dds_create_participant would create the domain implicitly from
  // CYCLONEDDS_URI or the defaults: refuse instead.
  if (!domain) throw Error(DDS_RETCODE_PRECONDITION_NOT_MET, "dds_create_participant: no domain");
  if (!security)
    return detail::check(dds_create_participant(domain.id(), nullptr, nullptr),
                         "dds_create_participant(" + std::to_string(domain.id()) + ")");
  // Cyclone refuses the participant (it logs why on stderr) if a plugin cannot be loaded, a
  // certificate is not signed by the CA or out of date, or a document's signature is wrong.
  const SecurityQos qos(*security);
  return detail::check(dds_create_participant(domain.id(), qos.qos, nullptr),
                       "secure dds_create_participant(" + std::to_string(domain.id()) + ") as " +
                           security->identity_certificate);
}
}  // namespace

Domain::Domain(std::uint32_t domain_id, const std::string& xml_config)
    : Entity(create_domain(domain_id, xml_config)), id_(domain_id) {}

Participant::Participant(const Domain& domain, const SecurityFiles* security)
    : Entity(create_participant(domain, security)), domain_id_(domain.id()) {}

}  // namespace consensus::dds
