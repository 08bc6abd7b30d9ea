#pragma once
// DDS Security for secure runs (docs/security.md): the documents Cyclone's built-in plugins
// read (governance, permissions), where a participant's files live, and the plugin paths.
// Only text and paths here (no dds.h): the launcher and consensus-security use it without the
// DDS library; Participant (domain.hpp) turns SecurityFiles into the participant's QoS.
#include <string>
#include <vector>

namespace consensus::dds {

/// One participant's security files (absolute paths). One CA signs the identities and the
/// governance and permissions documents, so it is both identity CA and permissions CA.
struct SecurityFiles {
  std::string ca_certificate;
  std::string identity_certificate;
  std::string private_key;  ///< PEM, unencrypted, mode 0600 (readable by its owner only)
  std::string governance;   ///< S/MIME signed governance document
  std::string permissions;  ///< S/MIME signed permissions of this participant
};

/// The layout of a security folder (one home for the file names): ca.pem, ca.key,
/// governance.p7s and, per participant NAME ("clock", "robot_3"), NAME.cert.pem, NAME.key.pem,
/// NAME.permissions.p7s.
SecurityFiles security_files(const std::string& folder, const std::string& participant);
std::string security_ca_key(const std::string& folder);
/// "clock" and "robot_<id>": participant names of the security folder, and the certificate
/// subjects' CN.
std::string clock_participant();
std::string robot_participant(int id);

/// Where Cyclone's built-in plugins are (configured at build time; Debian ships them in a
/// private folder of libddsc, which dlopen does not search, so the full path is used).
std::string security_plugin(const std::string& name);  // "auth", "ac" or "crypto"

/// Subject of a participant's certificate as openssl prints it with -nameopt RFC2253 and as
/// the permissions document must name it (no spaces after the commas).
std::string security_subject(const std::string& participant);

/// The governance document: unauthenticated participants refused, join access control on,
/// discovery and liveliness encrypted, every topic read- and write-access controlled, data
/// encrypted, submessages signed on the control topics (not on the sample topics: the cost of
/// paper case 1, see security.cpp), for every domain id 0..230.
std::string governance_xml();

/// Topics (exact names, no wildcards), in the listed partitions only, or, with none listed,
/// in the default partition only (Cyclone's access control checks a writer's or reader's
/// partitions at its creation and at every remote match).
struct TopicRights {
  std::vector<std::string> topics;
  std::vector<std::string> partitions;
};

/// What a participant may do: publish and subscribe these topic rights; everything else is
/// denied. Valid from `not_before` to `not_after` (ISO 8601, UTC).
struct Grants {
  std::string subject;
  std::vector<TopicRights> publish;
  std::vector<TopicRights> subscribe;
  std::string not_before = "2020-01-01T00:00:00";
  std::string not_after = "2099-12-31T23:59:59";
};
std::string permissions_xml(const std::vector<Grants>& grants);

}  // namespace consensus::dds
