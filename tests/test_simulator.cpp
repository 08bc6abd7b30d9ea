// End-to-end acceptance of SPEC 8: the shipped paper scenarios run through the in-process
// reference simulator reach SPEC's figures; the run folder is all-or-nothing; runs are
// deterministic; and consensus-sim behaves as a command-line tool.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <regex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/run/network_output.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/scenario/scenario.hpp"
#include "consensus/sim/simulator.hpp"

using consensus::run::check_robot_files;
using consensus::run::expected_csv_rows;
using consensus::run::require_room_for_run;
using consensus::run::robot_csv_name;
using consensus::run::robot_metrics_name;
using consensus::run::robot_network_name;
using consensus::run::run_size_bound;
using consensus::run::RunFolder;
using consensus::run::RunSummary;
using consensus::run::summarize_run;
using consensus::run::write_failed_run_summary;
using consensus::run::write_run_metadata;
using consensus::scenario::load_scenario_file;
using consensus::scenario::load_scenario_string;
using consensus::scenario::RobotSpec;
using consensus::scenario::Scenario;
using consensus::scenario::scenario_hash;
using consensus::sim::simulate;
using consensus::sim::SimulationOutcome;

namespace fs = std::filesystem;

namespace consensus {
namespace {

const char* const kHeader = "t,q1,q2,qdot1,qdot2,vhat1,vhat2,tau1,tau2,ahat1,ahat2,ahat3";

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string shipped(const std::string& name) {
  return std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/" + name + ".yaml";
}

/// This process's scratch folder: ctest runs each test as its own process, possibly in
/// parallel, so the pid keeps them apart.
fs::path scratch_root() {
  return fs::path(::testing::TempDir()) /
         ("consensus_test_simulator-" + std::to_string(::getpid()));
}

/// An empty folder under the scratch folder.
fs::path fresh_dir(const std::string& name) {
  const fs::path dir = scratch_root() / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

/// Removes the scratch folder after a fully passing run; a failing run keeps it to inspect.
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

/// The shipped scenario text with a shorter horizon; checkpoints beyond it would be refused, so
/// the horizon becomes the only checkpoint.
std::string shortened(const std::string& name, const std::string& horizon) {
  std::string text = read_text(shipped(name));
  text = std::regex_replace(text, std::regex(R"(horizon: [0-9.]+)"), "horizon: " + horizon);
  text = std::regex_replace(text, std::regex(R"(checkpoints: \[[^\]]*\])"),
                            "checkpoints: [" + horizon + "]");
  return text;
}

struct Csv {
  std::string text;
  std::string header;
  std::vector<std::vector<double>> rows;
  bool all_finite = true;
};

Csv read_csv(const fs::path& path) {
  Csv csv;
  csv.text = read_text(path);
  std::istringstream in(csv.text);
  std::getline(in, csv.header);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::istringstream fields(line);
    std::string field;
    while (std::getline(fields, field, ',')) {
      const double value = std::strtod(field.c_str(), nullptr);  // reads "nan"/"inf" too
      if (!std::isfinite(value)) csv.all_finite = false;
      row.push_back(value);
    }
    csv.rows.push_back(std::move(row));
  }
  return csv;
}

// Column indices of the 2-DOF CSV header.
enum Column { T = 0, Q1, Q2, QDOT1, QDOT2, VHAT1, VHAT2, TAU1, TAU2, AHAT1, AHAT2, AHAT3, COLS };

struct SimRun {
  Scenario scenario;
  SimulationOutcome outcome;
  RunSummary summary;
  fs::path dir;
  std::map<int, Csv> csv;  ///< by robot id

  double checkpoint(double t) const {
    for (const auto& [tc, spread] : summary.checkpoint_spread)
      if (tc == t) return spread;
    ADD_FAILURE() << "no checkpoint at t = " << t;
    return NAN;
  }
};

/// Runs a scenario as consensus-sim does (staging folder, metadata, summary, commit).
std::unique_ptr<SimRun> run_scenario(const Scenario& scenario, const fs::path& dir) {
  auto result = std::make_unique<SimRun>();
  result->scenario = scenario;
  result->dir = dir;
  RunFolder folder(dir.string(), true);
  result->outcome = simulate(scenario, folder.staging());
  write_run_metadata(folder.staging(), scenario, "test_simulator");
  result->summary = summarize_run(folder.staging(), scenario, result->outcome.failure);
  folder.commit();
  for (const RobotSpec& robot : scenario.robots)
    result->csv[robot.id] = read_csv(dir / robot_csv_name(robot.id));
  return result;
}

/// Each full paper scenario is simulated once per test binary and shared by the tests.
const SimRun& paper_run(const std::string& name) {
  static std::map<std::string, std::unique_ptr<SimRun>> cache;
  auto& slot = cache[name];
  if (!slot) {
    slot = run_scenario(load_scenario_file(shipped(name)), fresh_dir("paper-" + name) / "run");
  }
  return *slot;
}

void expect_completed(const SimRun& r) {
  EXPECT_EQ(r.outcome.failure, "");
  EXPECT_EQ(r.outcome.steps_done, r.scenario.steps);
  EXPECT_EQ(r.summary.status, "completed");
  EXPECT_TRUE(r.summary.finite);
  EXPECT_EQ(r.summary.final_time, r.scenario.horizon());
  for (const auto& [id, csv] : r.csv) {
    SCOPED_TRACE("robot " + std::to_string(id));
    EXPECT_EQ(csv.header, kHeader);
    EXPECT_TRUE(csv.all_finite);
    // One row every output.every steps plus t = 0.
    EXPECT_EQ(std::int64_t(csv.rows.size()), r.scenario.steps / r.scenario.output.every + 1);
    for (const auto& row : csv.rows) ASSERT_EQ(row.size(), std::size_t(COLS));
  }
}

// ---------------------------------------------------------------------------------------------
// SPEC 8 acceptance

TEST(PaperCase1, ConvergesToRobot5AtRest) {
  const SimRun& r = paper_run("paper-case1");
  expect_completed(r);
  EXPECT_LT(r.checkpoint(20.0), 1e-9);
  for (const auto& [id, csv] : r.csv) {
    EXPECT_NEAR(csv.rows.back()[Q1], 0.5, 1e-9) << "robot " << id;
    EXPECT_NEAR(csv.rows.back()[Q2], 0.8, 1e-9) << "robot " << id;
  }
  // Robot 5 receives nothing and starts at rest with vhat = 0: tau_5 = -K vhat_5 stays 0 and
  // nothing moves, to the bit.
  for (const auto& row : r.csv.at(5).rows) {
    ASSERT_EQ(row[Q1], 0.5) << "t = " << row[T];
    ASSERT_EQ(row[Q2], 0.8) << "t = " << row[T];
    ASSERT_EQ(row[QDOT1], 0.0);
    ASSERT_EQ(row[QDOT2], 0.0);
    ASSERT_EQ(row[TAU1], 0.0) << "t = " << row[T];
    ASSERT_EQ(row[TAU2], 0.0) << "t = " << row[T];
  }
  EXPECT_TRUE(r.summary.patch_held);
  EXPECT_LT(r.summary.patch_ratio, 1.0);
  EXPECT_NEAR(r.summary.patch_ratio, 0.376, 0.02);               // SPEC 8
  EXPECT_GT(r.summary.retractions, 0);                           // SPEC 6.2: required for case 1
  EXPECT_NEAR(double(r.summary.retractions), 307.0, 0.2 * 307);  // SPEC 8: 307 steps
  ASSERT_TRUE(r.summary.convergence_time.has_value());
}

TEST(PaperCase2, Delay002ConvergesToSpecPointWithoutRetraction) {
  const SimRun& r = paper_run("paper-case2-T0.02");
  expect_completed(r);
  EXPECT_LT(r.checkpoint(20.0), 1e-9);
  ASSERT_EQ(r.summary.consensus_point.size(), 2u);
  EXPECT_NEAR(r.summary.consensus_point[0], -0.104, 2e-3);  // SPEC 8
  EXPECT_NEAR(r.summary.consensus_point[1], 0.315, 2e-3);
  EXPECT_EQ(r.summary.retractions, 0);
  EXPECT_TRUE(r.summary.patch_held);
  // Unlike case 1, robot 5 has an in-neighbour and moves.
  EXPECT_NE(r.csv.at(5).rows.back()[Q1], 0.5);
}

TEST(PaperCase2, Delay1ConvergesSlowly) {
  const SimRun& r = paper_run("paper-case2-T1");
  expect_completed(r);
  EXPECT_LT(r.checkpoint(40.0), 0.05);  // SPEC 8: 0.0112
  EXPECT_TRUE(r.summary.patch_held);
  EXPECT_EQ(r.summary.retractions, 0);
  ASSERT_EQ(r.summary.consensus_point.size(), 2u);
  EXPECT_NEAR(r.summary.consensus_point[0], -0.018, 0.01);  // SPEC 8: "-> [-0.018, 0.347]"
  EXPECT_NEAR(r.summary.consensus_point[1], 0.347, 0.01);
}

// The reference table of SPEC 8. Our distributed ZOH rule for zero-delay edges (SPEC 7.1) makes
// case 1 differ from the prototype by O(h); measured, every checkpoint is within 3 % of the
// table, so 10 % flags a real change. Spreads at round-off level (SPEC: 3e-14 .. 5e-14) only have
// to stay at round-off level.
struct SpecRow {
  std::string scenario;
  std::vector<std::pair<double, double>> spread;  ///< (t, SPEC spread)
  double patch, peak_torque, peak_torque_after_settle;
};

TEST(PaperTable, CheckpointSpreadsMatchSpec) {
  const std::vector<SpecRow> table = {
      {"paper-case1",
       {{1, 0.549}, {2, 0.118}, {5, 9.3e-4}, {10, 2.8e-7}, {20, 5e-14}},
       0.376,
       81.6,
       15.0},
      {"paper-case2-T0.02",
       {{1, 0.286}, {2, 0.079}, {5, 1.6e-4}, {10, 4.0e-9}, {20, 3e-14}},
       0.482,
       117.0,
       8.8},
      {"paper-case2-T1",
       {{1, 1.525}, {2, 1.151}, {5, 0.739}, {10, 0.403}, {20, 0.114}, {40, 0.0112}},
       0.482,
       117.0,
       17.1},
  };
  for (const SpecRow& row : table) {
    SCOPED_TRACE(row.scenario);
    const SimRun& r = paper_run(row.scenario);
    ASSERT_EQ(r.summary.checkpoint_spread.size(), row.spread.size());
    for (const auto& [t, expected] : row.spread) {
      const double measured = r.checkpoint(t);
      if (expected < 1e-12)
        EXPECT_LT(measured, 1e-12) << "t = " << t;
      else
        EXPECT_NEAR(measured / expected, 1.0, 0.10) << "t = " << t << ": " << measured;
    }
    EXPECT_NEAR(r.summary.patch_ratio / row.patch, 1.0, 0.05);
    EXPECT_NEAR(r.summary.peak_torque / row.peak_torque, 1.0, 0.01);
    EXPECT_NEAR(r.summary.peak_torque_after_settle / row.peak_torque_after_settle, 1.0, 0.05);
  }
}

// ---------------------------------------------------------------------------------------------
// Run folder

// The up-front space check must never refuse a run that fits by a wide margin, nor let through
// one that does not: the bound covers what a real run wrote and is within 2x of it.
TEST(RunFolder, SizeBoundCoversARealRun) {
  const Scenario scenario = load_scenario_string(shortened("paper-case1", "2.0"), "case1");
  const auto run = run_scenario(scenario, fresh_dir("size"));
  std::uintmax_t written = 0;
  for (const auto& entry : fs::recursive_directory_iterator(run->dir))
    if (entry.is_regular_file()) written += entry.file_size();
  const std::uintmax_t bound = run_size_bound(scenario);
  EXPECT_GE(bound, written);
  EXPECT_LE(bound, 2 * written + 200000) << "written " << written;
  EXPECT_NO_THROW(require_room_for_run(scenario, run->dir.string()));
}

TEST(RunFolder, RefusesAnExistingTargetUnlessOverwrite) {
  const fs::path parent = fresh_dir("refuse");
  const fs::path target = parent / "run";
  fs::create_directories(target);
  write_text(target / "run.json", R"({"scenario_hash": "0123"})");  // a previous run's
  write_text(target / "robot_1.csv", "old");
  EXPECT_THROW(RunFolder(target.string(), false), std::runtime_error);
  EXPECT_EQ(read_text(target / "robot_1.csv"), "old");
  EXPECT_EQ(std::distance(fs::directory_iterator(parent), fs::directory_iterator()), 1);

  {
    RunFolder folder(target.string(), true);
    // Until commit() the old folder is untouched.
    EXPECT_EQ(read_text(target / "robot_1.csv"), "old");
    write_text(fs::path(folder.staging()) / "new.csv", "fresh");
    folder.commit();
  }
  EXPECT_FALSE(fs::exists(target / "robot_1.csv"));
  EXPECT_EQ(read_text(target / "new.csv"), "fresh");
  // Neither the staging folder nor the replaced one is left behind.
  EXPECT_EQ(std::distance(fs::directory_iterator(parent), fs::directory_iterator()), 1);
}

TEST(RunFolder, StagingIsRemovedWithoutCommit) {
  const fs::path parent = fresh_dir("staging");
  const fs::path target = parent / "run";
  std::string staging;
  try {
    RunFolder folder(target.string(), false);
    staging = folder.staging();
    EXPECT_EQ(folder.target(), target.string());
    EXPECT_NE(staging, target.string());
    EXPECT_TRUE(fs::is_directory(staging));
    write_text(fs::path(staging) / "robot_1.csv", "t\n");
    throw std::runtime_error("run failed");  // as when simulate() or the summary throws
  } catch (const std::runtime_error&) {
  }
  EXPECT_FALSE(staging.empty());
  EXPECT_FALSE(fs::exists(staging));
  EXPECT_FALSE(fs::exists(target));
  EXPECT_TRUE(fs::is_empty(parent));
}

TEST(RunFolder, CommittedRunHasEveryFile) {
  const fs::path dir = fresh_dir("committed");
  const fs::path file = dir / "short.yaml";
  const std::string text = shortened("paper-case1", "0.5");
  write_text(file, text);
  const Scenario scenario = load_scenario_file(file.string());
  ASSERT_EQ(scenario.steps, 500);
  const auto r = run_scenario(scenario, dir / "run");
  expect_completed(*r);
  EXPECT_EQ(r->summary.checkpoint_spread.size(), 1u);

  std::vector<std::string> expected = {"summary.json", "scenario.yaml", "run.json"};
  for (const RobotSpec& robot : scenario.robots) {
    expected.push_back(robot_csv_name(robot.id));
    expected.push_back(robot_metrics_name(robot.id));
    expected.push_back(robot_network_name(robot.id));  // its in-edges' figures (docs/networks.md)
    EXPECT_EQ(robot_csv_name(robot.id), "robot_" + std::to_string(robot.id) + ".csv");
    const std::string metrics = read_text(r->dir / robot_metrics_name(robot.id));
    EXPECT_NE(metrics.find("\"id\": " + std::to_string(robot.id)), std::string::npos);
    EXPECT_NE(metrics.find("\"status\": \"completed\""), std::string::npos);
  }
  std::vector<std::string> present;
  for (const auto& entry : fs::directory_iterator(r->dir))
    present.push_back(entry.path().filename().string());
  std::sort(expected.begin(), expected.end());
  std::sort(present.begin(), present.end());
  EXPECT_EQ(present, expected);
  EXPECT_EQ(read_text(r->dir / "scenario.yaml"), text);
  EXPECT_NE(read_text(r->dir / "run.json").find(scenario_hash(scenario)), std::string::npos);
  const std::string summary = read_text(r->dir / "summary.json");
  EXPECT_NE(summary.find("\"status\": \"completed\""), std::string::npos);
  EXPECT_NE(summary.find(scenario_hash(scenario)), std::string::npos);
  // Nothing but the scenario file and the run folder next to it (no staging leftovers).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 2);
}

// A complete run passes check_robot_files; each way a file can be cut is named, with the file,
// and summarize_run turns a cut metrics file into a message naming it (not a raw parse error).
TEST(RunFolder, CheckRobotFilesNamesWhatIsCut) {
  const fs::path dir = fresh_dir("check-files");
  const Scenario scenario = load_scenario_string(shortened("paper-case1", "0.5"), "short");
  const auto r = run_scenario(scenario, dir / "run");
  const std::string run = r->dir.string();
  EXPECT_EQ(expected_csv_rows(scenario), 51);  // steps 0, 10, ..., 500 (every 10)
  for (const RobotSpec& robot : scenario.robots)
    EXPECT_EQ(check_robot_files(run, scenario, robot.id), "") << "robot " << robot.id;

  const fs::path csv = r->dir / robot_csv_name(2);
  const std::string rows = read_text(csv);
  write_text(csv, rows.substr(0, rows.size() - 5));  // the last row lost its end
  EXPECT_NE(check_robot_files(run, scenario, 2).find(csv.string() + " is cut at row 51"),
            std::string::npos)
      << check_robot_files(run, scenario, 2);
  write_text(csv, rows.substr(0, rows.rfind('\n', rows.size() - 2) + 1));  // a whole row less
  EXPECT_NE(check_robot_files(run, scenario, 2).find(csv.string() + " has 50 rows, the run 51"),
            std::string::npos)
      << check_robot_files(run, scenario, 2);

  const fs::path metrics = r->dir / robot_metrics_name(3);
  const std::string json = read_text(metrics);
  write_text(metrics, json.substr(0, json.size() / 2));
  EXPECT_NE(
      check_robot_files(run, scenario, 3).find(metrics.string() + " is incomplete or not JSON"),
      std::string::npos)
      << check_robot_files(run, scenario, 3);
  try {
    summarize_run(run, scenario, "");
    ADD_FAILURE() << "a cut metrics file was summarized";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(metrics.string() + " is incomplete or not JSON"),
              std::string::npos)
        << e.what();
  }
  write_failed_run_summary(run, scenario, "cut files");
  EXPECT_NE(read_text(r->dir / "summary.json").find("robot_3.json is incomplete or not JSON"),
            std::string::npos);
  fs::remove(metrics);
  EXPECT_EQ(check_robot_files(run, scenario, 3), "missing " + metrics.string());
}

// ---------------------------------------------------------------------------------------------
// Determinism

TEST(Determinism, SameScenarioGivesIdenticalBytes) {
  // 1 s of case 1 covers the transient with its retractions; 0.5 s of case 2 T = 0.02 s covers
  // the delay queues.
  for (const auto& [name, horizon] : std::vector<std::pair<std::string, std::string>>{
           {"paper-case1", "1.0"}, {"paper-case2-T0.02", "0.5"}}) {
    SCOPED_TRACE(name);
    const fs::path dir = fresh_dir("determinism-" + name);
    const Scenario scenario = load_scenario_string(shortened(name, horizon), name);
    const auto a = run_scenario(scenario, dir / "a");
    const auto b = run_scenario(scenario, dir / "b");
    if (name == "paper-case1") {
      EXPECT_GT(a->summary.retractions, 0);
    }
    for (const RobotSpec& robot : scenario.robots) {
      EXPECT_EQ(a->csv.at(robot.id).text, b->csv.at(robot.id).text) << "robot " << robot.id;
      EXPECT_EQ(read_text(a->dir / robot_metrics_name(robot.id)),
                read_text(b->dir / robot_metrics_name(robot.id)));
    }
    EXPECT_EQ(read_text(a->dir / "summary.json"), read_text(b->dir / "summary.json"));
  }
}

// ---------------------------------------------------------------------------------------------
// consensus-sim as a process

struct Process {
  int exit_code = -1;
  std::string out, err;
};

/// Runs consensus-sim with `args` inside `dir`, capturing stdout and stderr.
Process consensus_sim(const fs::path& dir, const std::string& args) {
  const std::string binary = std::string(CONSENSUS_BINARY_DIR) + "/bin/consensus-sim";
  EXPECT_TRUE(fs::exists(binary)) << "build the consensus-sim target first: " << binary;
  const fs::path out = dir / ".." / (dir.filename().string() + ".stdout");
  const fs::path err = dir / ".." / (dir.filename().string() + ".stderr");
  const std::string command = "cd '" + dir.string() + "' && '" + binary + "' " + args + " >'" +
                              out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(command.c_str());
  Process p;
  p.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  p.out = read_text(out);
  p.err = read_text(err);
  return p;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::size_t entries(const fs::path& dir) {
  return std::size_t(std::distance(fs::directory_iterator(dir), fs::directory_iterator()));
}

TEST(ConsensusSim, RunsAndPrintsOneSummaryLine) {
  const fs::path dir = fresh_dir("sim-ok");
  write_text(dir / "short.yaml", shortened("paper-case2-T0.02", "0.5"));
  const Process p = consensus_sim(dir, "short.yaml --out run --quiet");
  EXPECT_EQ(p.exit_code, 0) << p.err;
  const std::vector<std::string> lines = lines_of(p.out);
  ASSERT_EQ(lines.size(), 1u) << p.out;
  EXPECT_EQ(lines[0].rfind("paper-case2-T0.02: completed at t = 0.5 s, spread ", 0), 0u)
      << lines[0];
  EXPECT_NE(lines[0].find("retractions 0"), std::string::npos) << lines[0];
  EXPECT_TRUE(fs::exists(dir / "run" / "summary.json"));
  EXPECT_EQ(read_text(dir / "run" / "scenario.yaml"), read_text(dir / "short.yaml"));

  // Without --quiet the same summary line comes first, then where the run went.
  const Process loud = consensus_sim(dir, "short.yaml --out run2");
  EXPECT_EQ(loud.exit_code, 0) << loud.err;
  const std::vector<std::string> loud_lines = lines_of(loud.out);
  ASSERT_EQ(loud_lines.size(), 2u) << loud.out;
  EXPECT_EQ(loud_lines[0], lines[0]);
  EXPECT_EQ(loud_lines[1], "run folder: run2");
  EXPECT_EQ(read_text(dir / "run" / "robot_3.csv"), read_text(dir / "run2" / "robot_3.csv"));
}

TEST(ConsensusSim, InvalidScenarioFailsWithLocationAndWritesNothing) {
  const fs::path dir = fresh_dir("sim-invalid");
  std::string text = shortened("paper-case1", "0.5");
  text = std::regex_replace(text, std::regex(R"(\n  K: 8\.0)"), "\n  K: -8.0");
  write_text(dir / "bad.yaml", text);
  // The line of "  K: -8.0" in the shipped text.
  int line = 0;
  {
    const std::vector<std::string> lines = lines_of(text);
    for (std::size_t i = 0; i < lines.size(); ++i)
      if (lines[i].rfind("  K: -8.0", 0) == 0) line = int(i) + 1;
  }
  ASSERT_GT(line, 0);
  for (const char* args : {"bad.yaml --out run", "bad.yaml"}) {  // explicit and default out
    SCOPED_TRACE(args);
    const Process p = consensus_sim(dir, args);
    EXPECT_NE(p.exit_code, 0);
    EXPECT_EQ(p.out, "");
    EXPECT_NE(p.err.find("bad.yaml:" + std::to_string(line) + ":6: controller.K: must be positive"),
              std::string::npos)
        << p.err;
    EXPECT_EQ(entries(dir), 1u) << "only bad.yaml may be there";
  }
  const Process missing = consensus_sim(dir, "absent.yaml --out run");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.err.find("absent.yaml: cannot open the file"), std::string::npos)
      << missing.err;
  EXPECT_EQ(entries(dir), 1u);
}

TEST(ConsensusSim, ExistingOutputNeedsOverwrite) {
  const fs::path dir = fresh_dir("sim-overwrite");
  write_text(dir / "short.yaml", shortened("paper-case1", "0.5"));
  fs::create_directories(dir / "run");
  write_text(dir / "run" / "keep.txt", "precious");

  const Process refused = consensus_sim(dir, "short.yaml --out run --quiet");
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.err.find("already exists"), std::string::npos) << refused.err;
  EXPECT_EQ(entries(dir / "run"), 1u);
  EXPECT_EQ(read_text(dir / "run" / "keep.txt"), "precious");
  EXPECT_EQ(entries(dir), 2u);  // short.yaml and run, no staging folder

  // --overwrite replaces only a run folder of this project (or an empty folder): not this one.
  const Process unrelated = consensus_sim(dir, "short.yaml --out run --overwrite --quiet");
  EXPECT_EQ(unrelated.exit_code, exit_code::kBadInput) << unrelated.err;
  EXPECT_NE(unrelated.err.find("is not a run folder of consensus"), std::string::npos)
      << unrelated.err;
  EXPECT_EQ(read_text(dir / "run" / "keep.txt"), "precious");
  EXPECT_EQ(entries(dir), 2u);

  fs::remove(dir / "run" / "keep.txt");  // an empty folder may be replaced
  const Process into_empty = consensus_sim(dir, "short.yaml --out run --overwrite --quiet");
  EXPECT_EQ(into_empty.exit_code, 0) << into_empty.err;
  const Process replaced = consensus_sim(dir, "short.yaml --out run --overwrite --quiet");
  EXPECT_EQ(replaced.exit_code, 0) << replaced.err;
  EXPECT_TRUE(fs::exists(dir / "run" / "robot_5.csv"));
  EXPECT_TRUE(fs::exists(dir / "run" / "summary.json"));
  EXPECT_EQ(entries(dir), 2u);  // the replaced folder is gone too
}

}  // namespace
}  // namespace consensus
