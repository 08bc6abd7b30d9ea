#include "security_material.hpp"

#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "consensus/run/run_output.hpp"

using consensus::run::write_text_file;
using consensus::scenario::EdgeSpec;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;

namespace fs = std::filesystem;

namespace consensus::security {

namespace {

// The material is made with libcrypto's C API in this process (OpenSSL 3, as Cyclone's plugins
// use): the same steps as the openssl commands in docs/security.md, but ~0.02 s instead of
// ~1 s of 23 openssl processes, which was half of a secure run's start-up; and no secret can
// appear on a command line because there is none. Keys carry no pass phrase: they are files
// of the user alone (mode 0600 in a 0700 folder).
std::string openssl_error(const std::string& what) {
  const unsigned long code = ERR_get_error();
  char text[256] = "unknown error";
  if (code) ERR_error_string_n(code, text, sizeof text);
  ERR_clear_error();
  return "OpenSSL could not " + what + ": " + text;
}

template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const { Free(p); }
};
using Key = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using Cert = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using Bio = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
using Pkcs7 = std::unique_ptr<PKCS7, Deleter<PKCS7, PKCS7_free>>;

void require(bool ok, const std::string& what) {
  if (!ok) throw std::runtime_error(openssl_error(what));
}

Key new_key(const std::string& whose) {
  Key key(EVP_EC_gen("P-256"));
  require(key != nullptr, "make the EC P-256 key of " + whose);
  return key;
}

void add_extension(X509* cert, X509* issuer, int nid, const char* value) {
  X509V3_CTX ctx;
  X509V3_set_ctx_nodb(&ctx);
  X509V3_set_ctx(&ctx, issuer, cert, nullptr, nullptr, 0);
  X509_EXTENSION* ext = X509V3_EXT_conf_nid(nullptr, &ctx, nid, value);
  require(ext != nullptr && X509_add_ext(cert, ext, -1) == 1, std::string("add ") + value);
  X509_EXTENSION_free(ext);
}

/// A certificate for `key` named O=consensus, CN=`cn`, signed by (issuer, issuer_key), or
/// self-signed as a CA when issuer is null. Valid from an hour ago for `days` days.
Cert make_certificate(EVP_PKEY* key, const std::string& cn, X509* issuer, EVP_PKEY* issuer_key,
                      long serial, int days) {
  Cert cert(X509_new());
  require(cert != nullptr, "allocate a certificate");
  X509* x = cert.get();
  X509_NAME* name = X509_get_subject_name(x);
  require(X509_set_version(x, 2) == 1 && ASN1_INTEGER_set(X509_get_serialNumber(x), serial) == 1 &&
              X509_gmtime_adj(X509_getm_notBefore(x), -3600) != nullptr &&
              X509_gmtime_adj(X509_getm_notAfter(x), long(days) * 86400) != nullptr &&
              X509_set_pubkey(x, key) == 1 &&
              X509_NAME_add_entry_by_txt(name, "O", MBSTRING_ASC,
                                         reinterpret_cast<const unsigned char*>("consensus"), -1,
                                         -1, 0) == 1 &&
              X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_ASC,
                                         reinterpret_cast<const unsigned char*>(cn.c_str()), -1, -1,
                                         0) == 1 &&
              X509_set_issuer_name(x, issuer ? X509_get_subject_name(issuer) : name) == 1,
          "fill in the certificate of " + cn);
  X509* signer = issuer ? issuer : x;
  add_extension(x, signer, NID_basic_constraints, issuer ? "CA:FALSE" : "critical,CA:TRUE");
  add_extension(x, signer, NID_key_usage,
                issuer ? "critical,digitalSignature,keyAgreement"
                       : "critical,digitalSignature,keyCertSign,cRLSign");
  add_extension(x, signer, NID_subject_key_identifier, "hash");
  require(X509_sign(x, issuer_key ? issuer_key : key, EVP_sha256()) > 0,
          "sign the certificate of " + cn);
  return cert;
}

Bio open_for_writing(const std::string& path) {
  Bio out(BIO_new_file(path.c_str(), "w"));  // fopen: 0666 & ~umask, i.e. 0600 here
  if (!out) throw std::runtime_error("cannot create " + path + ": " + std::strerror(errno));
  return out;
}

void write_key(const std::string& path, EVP_PKEY* key) {
  Bio out = open_for_writing(path);
  require(PEM_write_bio_PrivateKey(out.get(), key, nullptr, nullptr, 0, nullptr, nullptr) == 1,
          "write " + path);
}

void write_certificate(const std::string& path, X509* cert) {
  Bio out = open_for_writing(path);
  require(PEM_write_bio_X509(out.get(), cert) == 1, "write " + path);
}

/// `text` as S/MIME signed by the CA, clear text with a text/plain header (what
/// `openssl smime -sign -text` writes, and what Cyclone's access control plugin reads).
void write_signed(const std::string& path, const std::string& text, X509* ca, EVP_PKEY* ca_key) {
  const int flags = PKCS7_DETACHED | PKCS7_TEXT | PKCS7_STREAM;
  Bio in(BIO_new_mem_buf(text.data(), int(text.size())));
  require(in != nullptr, "buffer " + path);
  Pkcs7 p7(PKCS7_sign(ca, ca_key, nullptr, in.get(), flags));
  require(p7 != nullptr, "sign " + path);
  Bio out = open_for_writing(path);
  require(SMIME_write_PKCS7(out.get(), p7.get(), in.get(), flags) == 1, "write " + path);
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
  // The sample topics of its out-edges in the default partition, its Hello and Progress only
  // in its own partition; it reads the sample topics of its in-edges.
  dds::TopicRights sends;
  for (const EdgeSpec& e : scenario.edges)
    if (e.from == id) sends.topics.push_back(w::sample_topic_name(id, e.to));
  g.publish = {{{w::kHelloTopic, w::kProgressTopic}, {w::robot_partition(id)}}};
  if (!sends.topics.empty()) g.publish.insert(g.publish.begin(), sends);
  dds::TopicRights receives;
  for (const EdgeSpec& e : scenario.in_edges(id))
    receives.topics.push_back(w::sample_topic_name(e.from, id));
  receives.topics.push_back(w::kGrantTopic);
  receives.topics.push_back(w::kStopTopic);
  g.subscribe = {receives};
  return g;
}

dds::Grants clock_grants(const Scenario& scenario) {
  namespace w = dds::wire;
  dds::Grants g;
  g.subject = dds::security_subject(dds::clock_participant());
  g.publish = {{{w::kGrantTopic, w::kStopTopic}, {}}};
  dds::TopicRights robots{{w::kHelloTopic, w::kProgressTopic}, {}};
  for (const RobotSpec& r : scenario.robots) robots.partitions.push_back(w::robot_partition(r.id));
  g.subscribe = {{{w::kGrantTopic}, {}}, robots};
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
  std::vector<dds::Grants> grants = {clock_grants(scenario)};
  for (const RobotSpec& r : scenario.robots) {
    participants.push_back(dds::robot_participant(r.id));
    grants.push_back(robot_grants(scenario, r.id));
  }
  const dds::SecurityFiles shared = dds::security_files(folder_name, "");
  const Key ca_key = new_key("the CA");
  const Cert ca = make_certificate(ca_key.get(), "consensus run CA", nullptr, nullptr, 1, days);
  write_key(dds::security_ca_key(folder_name), ca_key.get());
  write_certificate(shared.ca_certificate, ca.get());

  long serial = 1;
  for (const std::string& p : participants) {
    const dds::SecurityFiles f = dds::security_files(folder_name, p);
    const Key key = new_key(p);
    const Cert cert = make_certificate(key.get(), p, ca.get(), ca_key.get(), ++serial, days);
    write_key(f.private_key, key.get());
    write_certificate(f.identity_certificate, cert.get());
  }

  // The documents, signed by the same CA (it is also the permissions CA); the unsigned .xml
  // stay next to them for reading.
  const std::string not_before = utc_in_days(-1), not_after = utc_in_days(days);
  const std::string governance = dds::governance_xml();
  write_text_file((folder / "governance.xml").string(), governance);
  write_signed(shared.governance, governance, ca.get(), ca_key.get());
  for (std::size_t i = 0; i < participants.size(); ++i) {
    grants[i].not_before = not_before;
    grants[i].not_after = not_after;
    const std::string permissions = dds::permissions_xml({grants[i]});
    write_text_file((folder / (participants[i] + ".permissions.xml")).string(), permissions);
    write_signed(dds::security_files(folder_name, participants[i]).permissions, permissions,
                 ca.get(), ca_key.get());
  }
}

namespace {
/// The <allow_rule> of a permissions document: what it grants, without its validity.
std::string allow_rule(const std::string& permissions) {
  const std::size_t begin = permissions.find("<allow_rule>");
  const std::size_t end = permissions.find("</allow_rule>");
  if (begin == std::string::npos || end == std::string::npos || end < begin) return "";
  return permissions.substr(begin, end - begin);
}
}  // namespace

std::string check_security_folder(const Scenario& scenario, const std::string& folder,
                                  const std::vector<std::string>& participants) {
  std::error_code error;
  const fs::file_status dir = fs::status(folder, error);
  if (error || !fs::is_directory(dir)) return "no security folder " + folder;
  // Whoever may change a trust file decides who joins the run: the folder and the CA
  // certificate, the governance and the permissions must be writable by their owner only
  // (this user or root), and the CA key, if it is here at all, readable by its owner only.
  auto loose = [&](const std::string& path, const std::string& what) -> std::string {
    struct stat info {};
    if (::stat(path.c_str(), &info) != 0) return "";
    if (info.st_uid != ::geteuid() && info.st_uid != 0)
      return "the " + what + " " + path + " belongs to uid " + std::to_string(info.st_uid) +
             ", who could rewrite it: refusing to trust it";
    if (info.st_mode & (S_IWGRP | S_IWOTH))
      return "the " + what + " " + path + " is writable by " +
             ((info.st_mode & S_IWOTH) ? "others" : "its group") + " (chmod go-w it): refusing " +
             "to trust it";
    return "";
  };
  if (std::string problem = loose(folder, "security folder"); !problem.empty()) return problem;
  {
    const std::string ca_key = dds::security_ca_key(folder);
    struct stat info {};
    if (::stat(ca_key.c_str(), &info) == 0 && (info.st_mode & 077) != 0)
      return "the CA key " + ca_key + " is readable by " +
             ((info.st_mode & 007) ? "others" : "its group") +
             " (chmod 600 it, or better keep it off the hosts that run: docs/security.md): "
             "refusing to use the folder";
  }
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
    for (const auto& [file, what] : {std::pair{f.ca_certificate, "CA certificate"},
                                     {f.governance, "governance document"},
                                     {f.permissions, "permissions document"}})
      if (std::string problem = loose(file, what); !problem.empty()) return problem;
    const fs::path unsigned_permissions = fs::path(folder) / (p + ".permissions.xml");
    if (std::string problem = loose(unsigned_permissions.string(), "permissions document");
        !problem.empty())
      return problem;
    if (fs::is_regular_file(unsigned_permissions, error)) {
      std::ifstream in(unsigned_permissions);
      std::ostringstream text;
      text << in.rdbuf();
      dds::Grants expected = clock_grants(scenario);
      if (p != dds::clock_participant())
        for (const RobotSpec& r : scenario.robots)
          if (p == dds::robot_participant(r.id)) expected = robot_grants(scenario, r.id);
      if (allow_rule(text.str()) != allow_rule(dds::permissions_xml({expected})))
        return "the permissions of " + p + " in " + folder + " were made for another graph than '" +
               scenario.name + "'s (make the folder for this scenario: consensus-security init)";
    }
    const fs::perms mode = fs::status(f.private_key).permissions();
    if ((mode & (fs::perms::group_all | fs::perms::others_all)) != fs::perms::none)
      return "the private key " + f.private_key +
             " is readable by others (chmod 600 it): refusing to use it";
  }
  return "";
}

namespace {

constexpr const char* kOwnerFile = "owner.pid";

// Folders consensus-security.* under `base`, of this user, whose owner pid no longer runs: a
// launcher killed by SIGKILL (or a crash) could not remove its run's keys; the next one does.
std::vector<std::string> remove_orphaned_folders(const fs::path& base) {
  std::vector<std::string> removed;
  std::error_code error;
  for (const auto& entry : fs::directory_iterator(base, error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("consensus-security.", 0) != 0) continue;
    struct stat info {};
    if (::lstat(entry.path().c_str(), &info) != 0 || !S_ISDIR(info.st_mode) ||
        info.st_uid != ::geteuid())
      continue;
    std::ifstream owner(entry.path() / kOwnerFile);
    long pid = 0;
    if (!(owner >> pid) || pid <= 0) continue;  // being made right now, or not ours
    if (::kill(pid_t(pid), 0) == 0 || errno != ESRCH) continue;  // its launcher still runs
    std::error_code ignored;
    fs::remove_all(entry.path(), ignored);
    removed.push_back(entry.path().string() + " (launcher pid " + std::to_string(pid) +
                      " is gone)");
  }
  return removed;
}

}  // namespace

RunSecurityFolder::RunSecurityFolder(const Scenario& scenario, std::vector<std::string>& removed) {
  const char* runtime = std::getenv("XDG_RUNTIME_DIR");
  const fs::path base = runtime && *runtime && fs::is_directory(runtime) ? runtime : "/tmp";
  removed = remove_orphaned_folders(base);
  std::string pattern = (base / "consensus-security.XXXXXX").string();
  if (!::mkdtemp(pattern.data()))
    throw std::runtime_error("cannot create a private folder in " + base.string() + ": " +
                             std::strerror(errno));
  // mkdtemp made it (0700); the material goes into a subfolder created by the generator.
  path_ = pattern;
  try {
    std::ofstream(fs::path(path_) / kOwnerFile) << ::getpid() << "\n";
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
