// consensus::error: each kind's exit status from the one table, and context said exactly once.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "consensus/error/error.hpp"
#include "consensus/exit_code/exit_code.hpp"

namespace error = consensus::error;
namespace exit_code = consensus::exit_code;
using error::Kind;

TEST(Error, EachKindHasItsExitStatus) {
  EXPECT_EQ(error::exit_status(Kind::BadInput), exit_code::kBadInput);
  EXPECT_EQ(error::exit_status(Kind::PreflightRefused), exit_code::kPreflightFailed);
  EXPECT_EQ(error::exit_status(Kind::Failure), exit_code::kFailure);
  EXPECT_EQ(error::exit_status(Kind::StoppedByOther), exit_code::kStoppedByOther);
  EXPECT_EQ(error::exit_status(Kind::Interrupted), exit_code::kInterrupted);
  EXPECT_EQ(error::Error(Kind::BadInput, "x").exit_status(), exit_code::kBadInput);
}

TEST(Error, AnyExceptionMapsToAStatus) {
  const error::Error bad(Kind::BadInput, "no such file");
  const std::runtime_error other("boom");
  EXPECT_EQ(error::exit_status_of(bad), exit_code::kBadInput);
  EXPECT_EQ(error::exit_status_of(other), exit_code::kFailure);  // not ours: a failure
  const std::exception& as_std = bad;                            // caught as std::exception
  EXPECT_EQ(error::exit_status_of(as_std), exit_code::kBadInput);
}

TEST(Error, FilePositionPrefix) {
  const error::Error e(Kind::BadInput, "must be >= 0", {-1, "", {"run.yaml", 3, 7, "graph.delay"}});
  EXPECT_STREQ(e.what(), "run.yaml:3:7: graph.delay: must be >= 0");
  EXPECT_EQ(e.detail(), "must be >= 0");
  const error::Error whole(Kind::BadInput, "cannot open the file",
                           {-1, "", {"run.yaml", 0, 0, ""}});
  EXPECT_STREQ(whole.what(), "run.yaml: cannot open the file");
  EXPECT_STREQ(error::Error(Kind::Failure, "plain").what(), "plain");
}

TEST(Error, RobotContextIsSaidOnce) {
  const error::Error about_2(Kind::Failure, "sent no state for 0.5 s", {2, "127.0.0.1:7400", {}});
  EXPECT_STREQ(about_2.what(), "robot 2 (127.0.0.1:7400): sent no state for 0.5 s");
  EXPECT_EQ(about_2.robot(), 2);
  // Naming robot 2 again adds nothing; an error of another cause gets the name once.
  EXPECT_EQ(error::naming_robot(about_2, 2), "robot 2 (127.0.0.1:7400): sent no state for 0.5 s");
  EXPECT_EQ(error::naming_robot(std::runtime_error("cannot open"), 2), "robot 2: cannot open");
  // An error about robot 3 seen by robot 2's process: both are named, each once.
  const error::Error about_3(Kind::Failure, "forged sample", {3, "", {}});
  EXPECT_EQ(error::naming_robot(about_3, 2), "robot 2: robot 3: forged sample");
  const std::string once = error::naming_robot(about_2, 2);
  EXPECT_EQ(once.find("robot 2"), once.rfind("robot 2"));
}
