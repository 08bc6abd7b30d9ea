#pragma once
// The security material of a secure run (docs/security.md): a CA, one identity per robot and
// one for the clock, the signed governance and one signed permissions document per
// participant, derived from the scenario's graph. Made with libcrypto (OpenSSL 3).
#include <string>
#include <vector>

#include "consensus/dds/security.hpp"
#include "consensus/dds/topic_names.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::security {

/// Topic permissions of robot `id`: publish the sample topics of its out-edges, and Hello and
/// Progress in its own partition (wire::robot_partition) only; subscribe to the sample topics
/// of its in-edges, Grant and Stop.
dds::Grants robot_grants(const scenario::Scenario& scenario, int id);
/// The clock: publish Grant and Stop; subscribe to Grant (a second clock) and to Hello and
/// Progress in every robot's partition.
dds::Grants clock_grants(const scenario::Scenario& scenario);

/// Creates `folder` (mode 0700; it must not exist) holding a new CA valid `days` days and the
/// material of the clock and every robot of `scenario`. Private keys get mode 0600. Throws
/// std::runtime_error naming the step that failed and what OpenSSL said.
void create_security_folder(const scenario::Scenario& scenario, const std::string& folder,
                            int days);

/// "" if `folder` holds everything the given participants need ("clock", "robot_3"), with no
/// private key readable by group or others, and permissions made for `scenario`'s graph (as
/// far as the unsigned NAME.permissions.xml next to the signed one shows); the first problem
/// otherwise. Cyclone checks the signed documents themselves when the processes start.
std::string check_security_folder(const scenario::Scenario& scenario, const std::string& folder,
                                  const std::vector<std::string>& participants);

/// A fresh private folder for one run's material, outside any run folder: under
/// $XDG_RUNTIME_DIR (else /tmp), mode 0700. Removed (with its keys) by the destructor.
class RunSecurityFolder {
 public:
  /// Also removes the folders of earlier launches of this user that were killed before their
  /// destructor ran (their owner's pid, in the folder, is gone); `removed` names them.
  RunSecurityFolder(const scenario::Scenario& scenario, std::vector<std::string>& removed);
  ~RunSecurityFolder();
  RunSecurityFolder(const RunSecurityFolder&) = delete;
  RunSecurityFolder& operator=(const RunSecurityFolder&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace consensus::security
