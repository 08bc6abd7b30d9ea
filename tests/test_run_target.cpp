// Where a run may write (--out): the refusal decision as a pure function of what lstat says,
// the facts this machine gives for real paths, and RunFolder's private staging folder.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "consensus/run/run_output.hpp"
#include "consensus/run/run_target.hpp"

using consensus::run::check_run_target;
using consensus::run::current_umask;
using consensus::run::run_target_refusal;
using consensus::run::RunFolder;
using consensus::run::RunTargetRefused;
using consensus::run::target_facts;
using consensus::run::TargetFacts;
using consensus::scenario::scenario_hash;

namespace consensus {
namespace {

namespace fs = std::filesystem;

fs::path scratch_root() {
  return fs::path(::testing::TempDir()) /
         ("consensus_test_run_target-" + std::to_string(::getpid()));
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = scratch_root() / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void write_text(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

void write_run_record(const fs::path& folder) {
  write_text(folder / "run.json", R"({"scenario": "x", "scenario_hash": "0123"})");
  write_text(folder / "robot_1.csv", "t,q1\n0,1\n");
}

class ScratchCleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    if (::testing::UnitTest::GetInstance()->Passed()) {
      std::error_code ignored;
      fs::remove_all(scratch_root(), ignored);
    }
  }
};
[[maybe_unused]] ::testing::Environment* const kScratchCleanup =
    ::testing::AddGlobalTestEnvironment(new ScratchCleanup);

TargetFacts previous_run() {
  TargetFacts f;
  f.exists = f.is_directory = f.has_run_record = true;
  return f;
}

bool refused(const TargetFacts& f, bool overwrite, const std::string& reason) {
  const std::string text = run_target_refusal("T", f, overwrite);
  EXPECT_NE(text.find(reason), std::string::npos) << "'" << text << "' lacks '" << reason << "'";
  return !text.empty();
}

TEST(RunTargetRefusal, AbsentTargetIsFree) {
  EXPECT_EQ(run_target_refusal("T", TargetFacts{}, false), "");
  EXPECT_EQ(run_target_refusal("T", TargetFacts{}, true), "");
}

TEST(RunTargetRefusal, PreviousRunFolderOrEmptyFolderMayBeReplaced) {
  EXPECT_EQ(run_target_refusal("T", previous_run(), true), "");
  TargetFacts empty;
  empty.exists = empty.is_directory = empty.empty = true;
  EXPECT_EQ(run_target_refusal("T", empty, true), "");
}

TEST(RunTargetRefusal, ExistingTargetNeedsOverwrite) {
  EXPECT_TRUE(refused(previous_run(), false, "already exists (use --overwrite"));
}

TEST(RunTargetRefusal, EachForbiddenTargetIsNamed) {
  TargetFacts f = previous_run();
  f.is_root = true;
  EXPECT_TRUE(refused(f, true, "is the root folder"));
  f = previous_run();
  f.is_home = true;
  EXPECT_TRUE(refused(f, true, "is your home folder"));
  f = previous_run();
  f.holds_working_dir = true;
  EXPECT_TRUE(refused(f, true, "the working directory or one of its parents"));
  EXPECT_TRUE(refused(f, false, "the working directory"));  // --out . without --overwrite too
  f = previous_run();
  f.is_mount_point = true;
  EXPECT_TRUE(refused(f, true, "is a mount point"));
  f = previous_run();
  f.is_symlink = true;
  f.is_directory = false;
  EXPECT_TRUE(refused(f, true, "is a symbolic link"));
  f = previous_run();
  f.owned_by_user = false;
  EXPECT_TRUE(refused(f, true, "belongs to another user"));
}

TEST(RunTargetRefusal, OnlyRunFoldersAreReplaced) {
  TargetFacts file;
  file.exists = true;  // a plain file: not a folder
  EXPECT_TRUE(refused(file, true, "is not a folder"));
  TargetFacts unrelated;
  unrelated.exists = unrelated.is_directory = true;  // thesis.tex only, no run.json
  unrelated.foreign_entry = "thesis.tex";
  EXPECT_TRUE(refused(unrelated, true, "is not a run folder of consensus"));
  TargetFacts mixed = previous_run();  // a run folder someone put a file into
  mixed.foreign_entry = "thesis.tex";
  EXPECT_TRUE(refused(mixed, true, "holds thesis.tex, which no run writes"));
  EXPECT_TRUE(refused(mixed, true, "nothing was removed"));
}

TEST(TargetFacts, OfRealPaths) {
  const fs::path dir = fresh_dir("facts");
  EXPECT_FALSE(target_facts((dir / "absent").string()).exists);

  const TargetFacts root = target_facts("/");
  EXPECT_TRUE(root.is_root);
  EXPECT_TRUE(root.holds_working_dir);
  EXPECT_TRUE(root.is_mount_point);

  const TargetFacts cwd = target_facts(".");
  EXPECT_TRUE(cwd.holds_working_dir);
  EXPECT_TRUE(target_facts("..").holds_working_dir);

  fs::create_directories(dir / "run");
  write_run_record(dir / "run");
  TargetFacts run = target_facts((dir / "run").string());
  EXPECT_TRUE(run.is_directory);
  EXPECT_TRUE(run.has_run_record);
  EXPECT_TRUE(run.owned_by_user);
  EXPECT_EQ(run.foreign_entry, "");
  EXPECT_FALSE(run.is_mount_point);
  fs::create_directories(dir / "run" / "figures");
  write_text(dir / "run" / "figures" / "spread.png", "png");
  EXPECT_EQ(target_facts((dir / "run").string()).foreign_entry, "");
  write_text(dir / "run" / "thesis.tex", "precious");
  EXPECT_EQ(target_facts((dir / "run").string()).foreign_entry, "thesis.tex");

  // A run.json that is not one of ours (no scenario_hash) does not make a run folder.
  fs::create_directories(dir / "other");
  write_text(dir / "other" / "run.json", R"({"name": "someone else's"})");
  EXPECT_FALSE(target_facts((dir / "other").string()).has_run_record);

  fs::create_symlink(dir / "run", dir / "link");
  EXPECT_TRUE(target_facts((dir / "link").string()).is_symlink);
  write_text(dir / "plain", "x");
  EXPECT_FALSE(target_facts((dir / "plain").string()).is_directory);

  const char* home = std::getenv("HOME");
  if (home && fs::is_directory(home)) {
    EXPECT_TRUE(target_facts(home).is_home);
  }
}

TEST(CheckRunTarget, RefusesBeforeTheRun) {
  const fs::path dir = fresh_dir("check");
  EXPECT_THROW(check_run_target(".", true), RunTargetRefused);
  EXPECT_THROW(check_run_target("./", false), RunTargetRefused);
  EXPECT_THROW(check_run_target("/", true), RunTargetRefused);
  EXPECT_THROW(check_run_target((dir / "a\nb").string(), false), RunTargetRefused);
  EXPECT_THROW(check_run_target((dir / "a\x1b[2Jb").string(), false), RunTargetRefused);
  try {
    check_run_target("/proc/nope/run", false);
    ADD_FAILURE() << "/proc/nope/run accepted";
  } catch (const RunTargetRefused& e) {
    EXPECT_NE(std::string(e.what()).find("cannot make folder /proc/nope"), std::string::npos)
        << e.what();
  }
  write_text(dir / "file", "x");
  try {
    check_run_target((dir / "file" / "run").string(), false);
    ADD_FAILURE() << "a run under a plain file accepted";
  } catch (const RunTargetRefused& e) {
    EXPECT_NE(std::string(e.what()).find("is not a folder"), std::string::npos) << e.what();
  }
  // Missing parents are made; the target itself is not.
  EXPECT_NO_THROW(check_run_target((dir / "new" / "deeper" / "run").string(), false));
  EXPECT_TRUE(fs::is_directory(dir / "new" / "deeper"));
  EXPECT_FALSE(fs::exists(dir / "new" / "deeper" / "run"));
}

TEST(RunFolder, StagingIsPrivateAndTheFinalFolderFollowsTheUmask) {
  const fs::path dir = fresh_dir("modes");
  const mode_t saved = ::umask(027);
  EXPECT_EQ(current_umask(), mode_t(027));
  {
    RunFolder folder((dir / "run").string(), false);
    struct stat info {};
    ASSERT_EQ(::lstat(folder.staging().c_str(), &info), 0);
    EXPECT_EQ(info.st_mode & 07777, mode_t(0700));
    EXPECT_EQ(info.st_uid, ::geteuid());
    // Not the predictable <target>.partial-<pid>: a random tail after the pid.
    EXPECT_NE(folder.staging(), (dir / "run").string() + ".partial-" + std::to_string(::getpid()));
    write_text(fs::path(folder.staging()) / "robot_1.csv", "t\n");
    folder.commit();
  }
  struct stat info {};
  ASSERT_EQ(::lstat((dir / "run").c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 07777, mode_t(0750));
  ::umask(saved);
}

TEST(RunFolder, ReplacesAPreviousRunAtomically) {
  const fs::path dir = fresh_dir("replace");
  fs::create_directories(dir / "run");
  write_run_record(dir / "run");
  {
    RunFolder folder((dir / "run").string(), true);
    write_text(fs::path(folder.staging()) / "summary.json", "{}");
    folder.commit();
  }
  EXPECT_TRUE(fs::exists(dir / "run" / "summary.json"));
  EXPECT_FALSE(fs::exists(dir / "run" / "robot_1.csv"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST(RunFolder, KeepsTheRunWhenTheTargetChangedMeanwhile) {
  const fs::path dir = fresh_dir("changed");
  fs::create_directories(dir / "run");
  write_run_record(dir / "run");
  std::string staging;
  {
    RunFolder folder((dir / "run").string(), true);
    staging = folder.staging();
    write_text(fs::path(staging) / "summary.json", "{}");
    write_text(dir / "run" / "thesis.tex", "written while the run ran");
    EXPECT_THROW(folder.commit(), std::runtime_error);
  }
  EXPECT_TRUE(fs::exists(dir / "run" / "thesis.tex"));
  EXPECT_TRUE(fs::exists(fs::path(staging) / "summary.json"));  // the run is not lost
}

TEST(RunFolder, AnotherUsersPartialFolderIsNotReported) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to give a folder to another user";
  const fs::path dir = fresh_dir("stale");
  // Two leftovers of dead pids: ours is reported, the other user's is not.
  const std::string dead = "999999999";
  fs::create_directories(dir / ("run.partial-" + dead + "-aaaaaa"));
  fs::create_directories(dir / ("run.partial-" + dead + "-bbbbbb"));
  ASSERT_EQ(::chown((dir / ("run.partial-" + dead + "-bbbbbb")).c_str(), 65534, 65534), 0);
  RunFolder folder((dir / "run").string(), false);
  ASSERT_EQ(folder.stale_partials().size(), 1u);
  EXPECT_NE(folder.stale_partials()[0].find("aaaaaa"), std::string::npos);
}

}  // namespace
}  // namespace consensus
