#include "consensus/dds/security.hpp"

#include <sstream>
#include <utility>

#include "consensus/dds/topic_names.hpp"

#ifndef CONSENSUS_DDS_SECURITY_PLUGIN_DIR
#error "CONSENSUS_DDS_SECURITY_PLUGIN_DIR must name the folder of libdds_security_*.so"
#endif

namespace consensus::dds {

namespace {
std::string in(const std::string& folder, const std::string& file) {
  return folder.empty() || folder.back() == '/' ? folder + file : folder + "/" + file;
}
}  // namespace

SecurityFiles security_files(const std::string& folder, const std::string& participant) {
  return SecurityFiles{in(folder, "ca.pem"), in(folder, participant + ".cert.pem"),
                       in(folder, participant + ".key.pem"), in(folder, "governance.p7s"),
                       in(folder, participant + ".permissions.p7s")};
}

std::string security_ca_key(const std::string& folder) { return in(folder, "ca.key"); }

std::string clock_participant() { return "clock"; }
std::string robot_participant(int id) { return "robot_" + std::to_string(id); }

std::string security_plugin(const std::string& name) {
  return std::string(CONSENSUS_DDS_SECURITY_PLUGIN_DIR) + "/libdds_security_" + name + ".so";
}

std::string security_subject(const std::string& participant) {
  return "CN=" + participant + ",O=consensus";
}

namespace {

// One topic rule: discovery, liveliness and data protected, read and write access controlled.
std::string topic_rule(const std::string& expression, const char* metadata_protection) {
  return std::string("        <topic_rule>\n") + "          <topic_expression>" + expression +
         "</topic_expression>\n" +
         "          <enable_discovery_protection>true</enable_discovery_protection>\n"
         "          <enable_liveliness_protection>true</enable_liveliness_protection>\n"
         "          <enable_read_access_control>true</enable_read_access_control>\n"
         "          <enable_write_access_control>true</enable_write_access_control>\n"
         "          <metadata_protection_kind>" +
         metadata_protection +
         "</metadata_protection_kind>\n"
         "          <data_protection_kind>ENCRYPT</data_protection_kind>\n"
         "        </topic_rule>\n";
}

}  // namespace

std::string governance_xml() {
  // Payloads encrypted (AES-GCM, which also authenticates them) on every topic; discovery and
  // liveliness encrypted. Submessages (heartbeats, acks, gaps) signed on the control topics, so
  // nobody without the keys can make a grant or stop vanish. Not on the sample topics (the
  // first rule matching a topic applies): a MAC on every submessage of the zero-delay cycle of
  // paper case 1 made its steady state 1.7-1.9x slower than a plain run; without it 1.2-1.3x
  // (docs/security.md, Cost). What an outsider can do there is the reliability protocol's
  // denial of service (a forged gap or ack loses a sample: the lockstep run stalls and fails),
  // never a changed sample: its content and step are inside the authenticated payload.
  // RTPS-level protection (a MAC per datagram) would add nothing the rest does not give.
  return R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
)" + topic_rule(std::string(wire::kAgentSampleTopic) + "_r*", "NONE") +
         topic_rule("*", "SIGN") + R"(      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
)";
}

std::string permissions_xml(const std::vector<Grants>& grants) {
  std::ostringstream x;
  x << R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
)";
  for (const Grants& g : grants) {
    x << "    <grant name=\"" << g.subject.substr(3, g.subject.find(',') - 3) << "\">\n"
      << "      <subject_name>" << g.subject << "</subject_name>\n"
      << "      <validity><not_before>" << g.not_before << "</not_before><not_after>" << g.not_after
      << "</not_after></validity>\n"
      << "      <allow_rule>\n"
      << "        <domains><id_range><min>0</min><max>230</max></id_range></domains>\n";
    for (const auto& [kind, rights] :
         {std::pair{"publish", &g.publish}, std::pair{"subscribe", &g.subscribe}})
      for (const TopicRights& r : *rights) {
        x << "        <" << kind << "><topics>\n";
        for (const std::string& t : r.topics) x << "          <topic>" << t << "</topic>\n";
        x << "        </topics>";
        if (!r.partitions.empty()) {
          x << "<partitions>\n";
          for (const std::string& p : r.partitions)
            x << "          <partition>" << p << "</partition>\n";
          x << "        </partitions>";
        }
        x << "</" << kind << ">\n";
      }
    x << "      </allow_rule>\n"
      << "      <default>DENY</default>\n"
      << "    </grant>\n";
  }
  x << "  </permissions>\n</dds>\n";
  return x.str();
}

}  // namespace consensus::dds
