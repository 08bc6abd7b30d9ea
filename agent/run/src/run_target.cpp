#include "consensus/run/run_target.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace fs = std::filesystem;

namespace consensus::run {

namespace {

/// `inner` is `outer` or lies below it (both canonical).
bool is_within(const fs::path& inner, const fs::path& outer) {
  auto i = inner.begin();
  for (auto o = outer.begin(); o != outer.end(); ++o, ++i) {
    if (o->empty()) continue;  // the empty last element of a path with a trailing slash
    if (i == inner.end() || *i != *o) return false;
  }
  return true;
}

fs::path canonical_or_empty(const fs::path& path) {
  std::error_code error;
  fs::path result = fs::canonical(path, error);
  return error ? fs::path() : result;
}

/// The mount points of /proc/self/mountinfo (field 5, with its octal escapes undone).
bool is_listed_mount_point(const fs::path& canonical) {
  std::ifstream in("/proc/self/mountinfo");
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::string id, parent, device, root, mount_point;
    if (!(fields >> id >> parent >> device >> root >> mount_point)) continue;
    std::string unescaped;
    for (std::size_t i = 0; i < mount_point.size(); ++i) {
      if (mount_point[i] == '\\' && i + 3 < mount_point.size()) {
        unescaped += char(std::strtol(mount_point.substr(i + 1, 3).c_str(), nullptr, 8));
        i += 3;
      } else {
        unescaped += mount_point[i];
      }
    }
    if (fs::path(unescaped) == canonical) return true;
  }
  return false;
}

/// A run.json or summary.json that this project wrote: a JSON object with its scenario_hash.
bool is_run_record(const fs::path& file) {
  struct stat info {};
  if (::lstat(file.c_str(), &info) != 0 || !S_ISREG(info.st_mode)) return false;
  std::ifstream in(file);
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  return j.is_object() && j.contains("scenario_hash") && j["scenario_hash"].is_string();
}

/// Entries a run folder holds: the files runs write (CSV, JSON, the scenario YAML, DDS XML,
/// traces, recordings, the port files of link runs) and consensus-plot's figures/ folder of PNG
/// files.
bool is_run_file(const fs::path& file) {
  struct stat info {};
  if (::lstat(file.c_str(), &info) != 0 || !S_ISREG(info.st_mode)) return false;
  const std::string ext = file.extension().string();
  for (const char* allowed : {".json", ".csv", ".yaml", ".xml", ".log", ".mcap", ".port"})
    if (ext == allowed) return true;
  return false;
}

std::string first_foreign_entry(const fs::path& folder) {
  std::error_code error;
  for (const auto& entry : fs::directory_iterator(folder, error)) {
    const fs::path& p = entry.path();
    if (p.filename().string() == "figures") {
      struct stat info {};
      if (::lstat(p.c_str(), &info) == 0 && S_ISDIR(info.st_mode)) {
        for (const auto& figure : fs::directory_iterator(p, error)) {
          struct stat f {};
          if (::lstat(figure.path().c_str(), &f) != 0 || !S_ISREG(f.st_mode) ||
              figure.path().extension().string() != ".png")
            return (fs::path("figures") / figure.path().filename()).string();
        }
        if (error) return "figures (unreadable: " + error.message() + ")";
        continue;
      }
    }
    if (!is_run_file(p)) return p.filename().string();
  }
  if (error) return ". (unreadable: " + error.message() + ")";
  return "";
}

[[noreturn]] void refuse(const std::string& text) { throw RunTargetRefused(text); }

/// Makes the missing folders of `parent`, one by one, naming the one that cannot be made.
void make_parent_folders(const fs::path& parent, const std::string& target) {
  fs::path prefix;
  for (const fs::path& part : parent) {
    prefix /= part;
    if (part.empty()) continue;
    struct stat info {};
    if (::stat(prefix.c_str(), &info) == 0) {
      if (!S_ISDIR(info.st_mode))
        refuse("cannot make the run folder " + target + ": " + prefix.string() +
               " is not a folder");
      continue;
    }
    if (errno != ENOENT)
      refuse("cannot make the run folder " + target + ": " + prefix.string() + ": " +
             std::strerror(errno));
    if (::mkdir(prefix.c_str(), 0777) != 0 && errno != EEXIST)  // the umask decides the mode
      refuse("cannot make folder " + prefix.string() + " (for the run folder " + target +
             "): " + std::strerror(errno));
  }
}

}  // namespace

std::string run_target_refusal(const std::string& target, const TargetFacts& f, bool overwrite) {
  if (!f.exists) return "";
  const std::string nothing = "; nothing was removed";
  if (f.is_root) return target + " is the root folder /: a run folder cannot replace it" + nothing;
  if (f.is_home)
    return target + " is your home folder ($HOME): a run folder cannot replace it" + nothing;
  if (f.holds_working_dir)
    return target +
           " is the working directory or one of its parents: the run folder could not be "
           "moved into place there (name a new folder, e.g. --out runs/NAME)" +
           nothing;
  if (f.is_symlink)
    return target + " is a symbolic link: name the run folder itself, not a link to it" + nothing;
  if (!overwrite) return "run folder " + target + " already exists (use --overwrite to replace it)";
  if (!f.is_directory)
    return target +
           " is not a folder (a plain file or a device): --overwrite replaces only a "
           "previous run folder or an empty folder" +
           nothing;
  if (f.is_mount_point)
    return target + " is a mount point: a run folder cannot be moved onto it" + nothing;
  if (!f.owned_by_user)
    return target + " belongs to another user: --overwrite replaces only your own run folders" +
           nothing;
  if (f.empty) return "";
  if (!f.has_run_record)
    return target +
           " is not a run folder of consensus (it has no run.json or summary.json of a run): "
           "--overwrite replaces only a previous run folder or an empty folder" +
           nothing;
  if (!f.foreign_entry.empty())
    return target + " holds " + f.foreign_entry +
           ", which no run writes: move it out of the run folder first" + nothing;
  return "";
}

TargetFacts target_facts(const std::string& path) {
  TargetFacts f;
  struct stat info {};
  if (::lstat(path.c_str(), &info) != 0)
    return f;  // absent (or unreachable: the parent checks say)
  f.exists = true;
  f.is_symlink = S_ISLNK(info.st_mode);
  f.is_directory = S_ISDIR(info.st_mode);
  f.owned_by_user = info.st_uid == ::geteuid();
  const fs::path canonical = canonical_or_empty(path);
  if (!canonical.empty()) {
    f.is_root = canonical == canonical.root_path();
    const char* home = std::getenv("HOME");
    if (home && *home) f.is_home = canonical_or_empty(home) == canonical;
    std::error_code error;
    const fs::path cwd = canonical_or_empty(fs::current_path(error));
    if (!cwd.empty()) f.holds_working_dir = is_within(cwd, canonical);
  }
  if (f.is_symlink || !f.is_directory) return f;
  struct stat parent {};
  const std::string up = path + "/..";
  f.is_mount_point = f.is_root || (::stat(up.c_str(), &parent) == 0 &&
                                   (parent.st_dev != info.st_dev || parent.st_ino == info.st_ino));
  if (!f.is_mount_point && !canonical.empty()) f.is_mount_point = is_listed_mount_point(canonical);
  std::error_code error;
  f.empty = fs::is_empty(path, error) && !error;
  if (!f.empty) {
    f.has_run_record = is_run_record(fs::path(path) / "run.json") ||
                       is_run_record(fs::path(path) / "summary.json");
    f.foreign_entry = first_foreign_entry(path);
  }
  return f;
}

void check_run_folder_name(const std::string& given) {
  if (given.empty()) refuse("the run folder name (--out) is empty");
  for (std::size_t i = 0; i < given.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(given[i]);
    if (c < 0x20 || c == 0x7f) {
      char code[8];
      std::snprintf(code, sizeof code, "0x%02x", c);
      refuse("the run folder name (--out) contains a control character (" + std::string(code) +
             " at byte " + std::to_string(i + 1) + "): name the folder without one");
    }
  }
}

void check_run_target(const std::string& given, bool overwrite) {
  check_run_folder_name(given);
  std::string target = given;
  while (target.size() > 1 && target.back() == '/') target.pop_back();
  const std::string refusal = run_target_refusal(target, target_facts(target), overwrite);
  if (!refusal.empty()) refuse(refusal);
  const fs::path name = fs::path(target).filename();
  if (name == "." || name == ".." || name.empty())
    refuse(target + " does not name a folder of its own (it ends in '" + name.string() +
           "'): name the run folder itself");

  // The staging folder is made next to the target and renamed onto it: the parent must be a
  // folder the user can write, on a writable file system.
  const fs::path parent =
      fs::path(target).has_parent_path() ? fs::path(target).parent_path() : fs::path(".");
  make_parent_folders(parent, target);
  if (::faccessat(AT_FDCWD, parent.c_str(), W_OK | X_OK, AT_EACCESS) != 0)
    refuse("cannot write in " + parent.string() + ", the parent of the run folder " + target +
           ": " + std::strerror(errno));
  struct statvfs volume {};
  if (::statvfs(parent.c_str(), &volume) == 0 && (volume.f_flag & ST_RDONLY))
    refuse("cannot write in " + parent.string() + ", the parent of the run folder " + target +
           ": it is on a read-only file system");
}

mode_t current_umask() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("Umask:", 0) == 0) return mode_t(std::strtol(line.c_str() + 6, nullptr, 8));
  const mode_t mask = ::umask(022);  // no /proc: read it by setting it, and put it back
  ::umask(mask);
  return mask;
}

}  // namespace consensus::run
