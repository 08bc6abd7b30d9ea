#include "security_material.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "consensus/run_output.hpp"

namespace fs = std::filesystem;

namespace consensus::security {

namespace {

// openssl runs as a program, not through libcrypto's C API: every step is then one line that
// can be checked by hand (docs/security.md shows the same commands for a lab's own CA), and it
// takes ~10 ms per step. Nothing secret is on a command line: keys are written to and read from
// files in a folder only the user can enter, and carry no pass phrase.
struct Job {
  std::string what;  ///< "the certificate of robot_3"
  std::vector<std::string> argv;
};

/// Runs `jobs` side by side (they are independent), waits for all; throws on the first failure
/// with what openssl said.
void run_all(const std::vector<Job>& jobs, const fs::path& folder) {
  struct Running {
    pid_t pid;
    fs::path log;
  };
  std::vector<Running> running;
  std::string failure;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const fs::path log = folder / (".openssl-" + std::to_string(i) + ".log");
    posix_spawn_file_actions_t files;
    posix_spawn_file_actions_init(&files);
    posix_spawn_file_actions_addopen(&files, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    posix_spawn_file_actions_adddup2(&files, 1, 2);
    posix_spawn_file_actions_addopen(&files, 0, "/dev/null", O_RDONLY, 0);
    std::vector<char*> args;
    for (const std::string& a : jobs[i].argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    pid_t pid = -1;
    const int error = posix_spawnp(&pid, "openssl", &files, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&files);
    if (error != 0) {
      failure = "cannot run openssl for " + jobs[i].what + ": " + std::strerror(error) +
                (error == ENOENT ? " (install it: apt-get install openssl)" : "");
      break;
    }
    running.push_back({pid, log});
  }
  for (std::size_t i = 0; i < running.size(); ++i) {
    int status = 0;
    while (waitpid(running[i].pid, &status, 0) < 0 && errno == EINTR) {
    }
    if (failure.empty() && !(WIFEXITED(status) && WEXITSTATUS(status) == 0)) {
      std::ifstream in(running[i].log);
      std::ostringstream said;
      said << in.rdbuf();
      std::string text = said.str();
      while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
      failure = "openssl failed to make " + jobs[i].what + ": " + text;
    }
    std::error_code ignored;
    fs::remove(running[i].log, ignored);
  }
  if (!failure.empty()) throw std::runtime_error(failure);
}

/// ISO 8601 UTC of now + `days`.
std::string utc_in_days(int days) {
  const std::time_t t = std::time(nullptr) + std::time_t(days) * 86400;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%S", &tm);
  return text;
}

/// Files made under this umask are the user's alone (keys 0600, the rest 0600 too).
class PrivateUmask {
 public:
  PrivateUmask() : saved_(::umask(077)) {}
  ~PrivateUmask() { ::umask(saved_); }

 private:
  mode_t saved_;
};

}  // namespace

dds::Grants robot_grants(const Scenario& scenario, int id) {
  namespace w = dds::wire;
  dds::Grants g;
  g.subject = dds::security_subject(dds::robot_participant(id));
  g.publish = {w::sample_topic_name(id), w::kHelloTopic, w::kProgressTopic};
  for (const EdgeSpec& e : scenario.in_edges(id))
    g.subscribe.push_back(w::sample_topic_name(e.from));
  g.subscribe.push_back(w::kGrantTopic);
  g.subscribe.push_back(w::kStopTopic);
  return g;
}

dds::Grants clock_grants() {
  namespace w = dds::wire;
  dds::Grants g;
  g.subject = dds::security_subject(dds::clock_participant());
  g.publish = {w::kGrantTopic, w::kStopTopic};
  g.subscribe = {w::kHelloTopic, w::kProgressTopic, w::kGrantTopic};
  return g;
}

void create_security_folder(const Scenario& scenario, const std::string& folder_name, int days) {
  if (days < 1) throw std::invalid_argument("security material must be valid for >= 1 day");
  const fs::path folder(folder_name);
  const PrivateUmask private_files;
  if (!fs::create_directory(folder))
    throw std::runtime_error("security folder " + folder_name + " already exists");
  fs::permissions(folder, fs::perms::owner_all, fs::perm_options::replace);

  std::vector<std::string> participants = {dds::clock_participant()};
  std::vector<dds::Grants> grants = {clock_grants()};
  for (const RobotSpec& r : scenario.robots) {
    participants.push_back(dds::robot_participant(r.id));
    grants.push_back(robot_grants(scenario, r.id));
  }
  const std::string ca = (folder / "ca.pem").string();
  const std::string ca_key = dds::security_ca_key(folder_name);
  const std::string valid = std::to_string(days);
  const std::vector<std::string> new_ec_key = {"-newkey", "ec", "-pkeyopt",
                                               "ec_paramgen_curve:prime256v1", "-nodes"};
  auto args = [](std::initializer_list<std::vector<std::string>> parts) {
    std::vector<std::string> all;
    for (const auto& p : parts) all.insert(all.end(), p.begin(), p.end());
    return all;
  };

  run_all({{"the CA", args({{"openssl", "req", "-x509", "-new", "-batch"},
                            new_ec_key,
                            {"-keyout", ca_key, "-out", ca, "-days", valid, "-subj",
                             "/O=consensus/CN=consensus run CA"}})}},
          folder);

  // Keys and certificate requests, then certificates signed by the CA.
  std::vector<Job> requests, signatures;
  int serial = 1;
  for (const std::string& p : participants) {
    const dds::SecurityFiles f = dds::security_files(folder_name, p);
    const std::string request = (folder / (p + ".csr")).string();
    requests.push_back({"the key of " + p, args({{"openssl", "req", "-new", "-batch"},
                                                 new_ec_key,
                                                 {"-keyout", f.private_key, "-out", request,
                                                  "-subj", "/O=consensus/CN=" + p}})});
    signatures.push_back(
        {"the certificate of " + p,
         {"openssl", "x509", "-req", "-in", request, "-CA", ca, "-CAkey", ca_key, "-set_serial",
          std::to_string(++serial), "-days", valid, "-out", f.identity_certificate}});
  }
  run_all(requests, folder);

  // The documents, signed by the same CA (it is also the permissions CA).
  const std::string not_before = utc_in_days(-1), not_after = utc_in_days(days);
  write_text_file((folder / "governance.xml").string(), dds::governance_xml());
  signatures.push_back(
      {"the governance document",
       {"openssl", "smime", "-sign", "-text", "-in", (folder / "governance.xml").string(), "-out",
        dds::security_files(folder_name, "x").governance, "-signer", ca, "-inkey", ca_key}});
  for (std::size_t i = 0; i < participants.size(); ++i) {
    grants[i].not_before = not_before;
    grants[i].not_after = not_after;
    const std::string xml = (folder / (participants[i] + ".permissions.xml")).string();
    write_text_file(xml, dds::permissions_xml({grants[i]}));
    signatures.push_back({"the permissions of " + participants[i],
                          {"openssl", "smime", "-sign", "-text", "-in", xml, "-out",
                           dds::security_files(folder_name, participants[i]).permissions, "-signer",
                           ca, "-inkey", ca_key}});
  }
  run_all(signatures, folder);
  for (const std::string& p : participants) fs::remove(folder / (p + ".csr"));
}

std::string check_security_folder(const std::string& folder,
                                  const std::vector<std::string>& participants) {
  std::error_code error;
  const fs::file_status dir = fs::status(folder, error);
  if (error || !fs::is_directory(dir)) return "no security folder " + folder;
  for (const std::string& p : participants) {
    const dds::SecurityFiles f = dds::security_files(folder, p);
    for (const auto& [file, what] : {std::pair{f.ca_certificate, "CA certificate"},
                                     {f.governance, "governance document"},
                                     {f.identity_certificate, "certificate"},
                                     {f.private_key, "private key"},
                                     {f.permissions, "permissions document"}}) {
      if (!fs::is_regular_file(file, error))
        return folder + " has no " + what +
               (std::string(what) == "CA certificate" || std::string(what) == "governance document"
                    ? ""
                    : " of " + p) +
               " (" + file + ")";
    }
    const fs::perms mode = fs::status(f.private_key).permissions();
    if ((mode & (fs::perms::group_all | fs::perms::others_all)) != fs::perms::none)
      return "the private key " + f.private_key +
             " is readable by others (chmod 600 it): refusing to use it";
  }
  return "";
}

RunSecurityFolder::RunSecurityFolder(const Scenario& scenario) {
  const char* runtime = std::getenv("XDG_RUNTIME_DIR");
  const fs::path base = runtime && *runtime && fs::is_directory(runtime) ? runtime : "/tmp";
  std::string pattern = (base / "consensus-security.XXXXXX").string();
  if (!::mkdtemp(pattern.data()))
    throw std::runtime_error("cannot create a private folder in " + base.string() + ": " +
                             std::strerror(errno));
  // mkdtemp made it (0700); the material goes into a subfolder created by the generator.
  path_ = pattern;
  try {
    create_security_folder(scenario, path_ + "/run", 2);
  } catch (...) {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
    throw;
  }
  path_ += "/run";
}

RunSecurityFolder::~RunSecurityFolder() {
  std::error_code ignored;
  fs::remove_all(fs::path(path_).parent_path(), ignored);
}

}  // namespace consensus::security
