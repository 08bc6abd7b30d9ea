#pragma once
// Where a run may write its folder (--out), decided before the run starts: which targets are
// refused, which existing folders --overwrite may replace, and that the final rename of the
// staging folder onto the target can work (docs/architecture.md, "What a run folder holds").
#include <sys/types.h>

#include <stdexcept>
#include <string>

#include "consensus/error/error.hpp"

namespace consensus::run {

/// A --out that is refused before anything runs (error::Kind::BadInput: the programs exit with
/// exit_code::kBadInput).
class RunTargetRefused : public error::Error {
 public:
  explicit RunTargetRefused(std::string what)
      : error::Error(error::Kind::BadInput, std::move(what)) {}
};

/// What the file system says of an existing target (from lstat and a look inside), so that
/// the decision is a pure function of it (run_target_refusal).
struct TargetFacts {
  bool exists = false;
  bool is_directory = false;
  bool is_symlink = false;
  bool is_root = false;            ///< the file system's root, "/"
  bool is_home = false;            ///< $HOME
  bool holds_working_dir = false;  ///< the working directory or one of its parents
  bool is_mount_point = false;     ///< another file system (or bind mount) is mounted there
  bool owned_by_user = true;       ///< st_uid is the effective user's
  bool empty = false;              ///< a folder with no entries
  bool has_run_record = false;     ///< run.json or summary.json written by this project
  std::string foreign_entry;       ///< the first entry no run writes, "" if none
};

/// "" if a run may write `target` (the name as given, used in the message), the reason
/// otherwise: "/", $HOME, the working directory and its parents, mount points and symbolic
/// links are refused always; an existing target needs `overwrite`, and then must be an empty
/// folder or a previous run folder of this project (its run.json or summary.json, nothing
/// else but run files) that belongs to the user.
std::string run_target_refusal(const std::string& target, const TargetFacts& facts, bool overwrite);

/// The facts of `path` on this machine: lstat, /proc/self/mountinfo, $HOME, the working
/// directory, and the entries of a folder.
TargetFacts target_facts(const std::string& path);

/// Refuses (RunTargetRefused) an empty --out or one with a control character, naming the byte.
void check_run_folder_name(const std::string& target);

/// The whole check of a --out, made before the run starts: no control characters, the target
/// as run_target_refusal decides, its parent folders made (naming the one that cannot be
/// made), and the parent a writable folder on a writable file system, where the staging
/// folder and its rename onto the target work. Throws RunTargetRefused.
void check_run_target(const std::string& target, bool overwrite);

/// The process's file mode creation mask (from /proc/self/status, without changing it).
mode_t current_umask();

}  // namespace consensus::run
