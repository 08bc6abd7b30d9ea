// The launcher's decisions without processes (launch/launcher/supervision.hpp, launch_plan.hpp;
// docs/architecture.md, "The clock protocol"): over a fake process table with a fake clock, the
// first failure stops everything and is named by its true cause (a robot's own failure, the
// clock gone, the wall-time limit, an interrupt), a child that ignores SIGTERM is killed and
// named; the plan of a 3-robot run on one host lists exactly its processes and arguments,
// keys only over inherited descriptors; and a failed start leaves nothing running.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "consensus/exit_code/exit_code.hpp"
#include "launch_plan.hpp"
#include "supervision.hpp"

namespace consensus::launcher {
namespace {

using namespace std::chrono_literals;
using std::chrono::milliseconds;

/// Children whose exits the test scripts in fake milliseconds; time passes only in wait().
class FakeProcessTable : public ProcessTable {
 public:
  struct Script {
    std::string name;
    std::optional<milliseconds> exits_at;  ///< by itself, with `status`
    ExitStatus status = ExitStatus::exited(0);
    /// After SIGTERM: exits this much later with `on_term_status`; nothing = ignores it.
    std::optional<milliseconds> exits_after_term = 50ms;
    ExitStatus on_term_status = ExitStatus::killed_by(15);
    std::string report;  ///< what it writes to its report pipe when it exits
  };

  explicit FakeProcessTable(std::vector<Script> scripts) : scripts_(std::move(scripts)) {
    for (std::size_t i = 0; i < scripts_.size(); ++i)
      children_.push_back(SupervisedChild{scripts_[i].name, long(100 + i), true, {}});
    reaped_.assign(scripts_.size(), false);
    reports_.assign(scripts_.size(), "");
  }

  std::vector<SupervisedChild>& children() { return children_; }
  /// "TERM robot 2 at 3100 ms", "KILL ..." in the order sent.
  const std::vector<std::string>& signals() const { return signals_; }
  milliseconds elapsed() const { return now_; }
  void interrupt_at(milliseconds at) { interrupt_at_ = at; }
  void clock_says_at(milliseconds at, const std::string& text) { clock_says_ = {at, text}; }

  /// start() of a process named `name` throws `why`.
  void refuse_start(const std::string& name, const std::string& why) { refusals_[name] = why; }
  /// reported_address() of the consensus-robot of robot `id`: `address`, or throws `why`.
  void robot_reports(int id, const std::string& address) { addresses_[id] = address; }
  const std::vector<std::vector<std::string>>& started() const { return started_; }

  // ---- ProcessTable
  void start(const PlannedProcess& process, const std::vector<std::string>& argv) override {
    if (refusals_.count(process.name)) throw std::runtime_error(refusals_[process.name]);
    Script s;
    s.name = process.name;
    scripts_.push_back(s);
    children_.push_back(SupervisedChild{s.name, long(100 + children_.size()), true, {}});
    reaped_.push_back(false);
    reports_.emplace_back();
    started_.push_back(argv);
    started_ids_.push_back(process.robot_id);
  }
  std::string reported_address(std::size_t child) override {
    const auto found = addresses_.find(started_ids_.at(child));
    if (found == addresses_.end())
      throw std::runtime_error(children_.at(child).name + " reported no port within 10 s");
    return found->second;
  }
  std::optional<Exit> reap() override {
    for (std::size_t i = 0; i < scripts_.size(); ++i)
      if (!reaped_[i] && scripts_[i].exits_at && *scripts_[i].exits_at <= now_) {
        reaped_[i] = true;
        reports_[i] = scripts_[i].report;
        return Exit{i, scripts_[i].status};
      }
    return std::nullopt;
  }
  void wait(milliseconds timeout) override { now_ += timeout; }
  void terminate(std::size_t child) override {
    signals_.push_back("TERM " + scripts_[child].name + " at " + std::to_string(now_.count()) +
                       " ms");
    Script& s = scripts_[child];
    if (s.exits_after_term && (!s.exits_at || *s.exits_at > now_ + *s.exits_after_term)) {
      s.exits_at = now_ + *s.exits_after_term;
      s.status = s.on_term_status;
    }
  }
  void kill(std::size_t child) override {
    signals_.push_back("KILL " + scripts_[child].name + " at " + std::to_string(now_.count()) +
                       " ms");
    scripts_[child].exits_at = now_;
    scripts_[child].status = ExitStatus::killed_by(9);
  }
  Clock::time_point now() override { return Clock::time_point(now_); }
  bool interrupted() override { return interrupt_at_ && now_ >= *interrupt_at_; }
  void read_reports() override {}
  void service() override { ++turns_; }
  std::string clock_report() const override {
    return clock_says_.second.empty() || now_ < clock_says_.first ? "" : clock_says_.second;
  }
  std::string report(std::size_t child) const override { return reports_[child]; }

  int turns_ = 0;

 private:
  std::vector<Script> scripts_;
  std::vector<SupervisedChild> children_;
  std::vector<bool> reaped_;
  std::vector<std::string> reports_;
  std::vector<std::string> signals_;
  milliseconds now_{0};
  std::optional<milliseconds> interrupt_at_;
  std::pair<milliseconds, std::string> clock_says_;
  std::map<std::string, std::string> refusals_;
  std::map<int, std::string> addresses_;
  std::vector<std::vector<std::string>> started_;
  std::vector<int> started_ids_;
};

SupervisionRules rules() {
  SupervisionRules r;  // the launcher's delays: 3 s to SIGTERM, 5 s more to SIGKILL
  r.limit = 60s;
  return r;
}

/// The clock and robots 1..3, none of which exits by itself unless the test says so.
std::vector<FakeProcessTable::Script> clock_and_three_robots() {
  std::vector<FakeProcessTable::Script> s(4);
  s[0].name = "clock";
  for (int i = 1; i <= 3; ++i) s[std::size_t(i)].name = "robot " + std::to_string(i);
  return s;
}

TEST(LaunchSupervision, SuccessWhenEveryChildExitsZero) {
  auto s = clock_and_three_robots();
  for (std::size_t i = 0; i < s.size(); ++i) s[i].exits_at = milliseconds(500 + 10 * i);
  FakeProcessTable table(s);
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(result.failure, "");
  EXPECT_TRUE(result.killed.empty());
  EXPECT_TRUE(table.signals().empty());
  EXPECT_EQ(launch_exit_code(result.failure), exit_code::kSuccess);
  for (const SupervisedChild& c : table.children()) EXPECT_FALSE(c.running);
}

TEST(LaunchSupervision, ARobotThatFailsFirstIsNamedAndTheOthersAreStopped) {
  auto s = clock_and_three_robots();
  s[2].exits_at = 200ms;  // robot 2 fails by itself
  s[2].status = ExitStatus::exited(1);
  // The clock's account comes after; the survivors exit only when the launcher stops them,
  // robot 1 with "stopped by another", a consequence.
  s[1].on_term_status = ExitStatus::exited(exit_code::kStoppedByOther);
  FakeProcessTable table(s);
  table.clock_says_at(250ms, "robot 2 failed at step 41: its plant diverged\nmore");
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(result.failure,
            "robot 2 (pid 102) exited with status 1: robot 2 failed at step 41: its plant "
            "diverged");
  EXPECT_EQ(launch_exit_code(result.failure), exit_code::kFailure);
  // SIGTERM to each survivor once, 3 s after the failure (the clock tells them first).
  const std::vector<std::string> expected = {"TERM clock at 3200 ms", "TERM robot 1 at 3200 ms",
                                             "TERM robot 3 at 3200 ms"};
  EXPECT_EQ(table.signals(), expected);
  EXPECT_TRUE(result.killed.empty());
  for (const SupervisedChild& c : table.children()) EXPECT_FALSE(c.running);
}

TEST(LaunchSupervision, ARobotsOwnReportWinsOverTheClocksAccount) {
  auto s = clock_and_three_robots();
  s[3].exits_at = 100ms;
  s[3].status = ExitStatus::exited(1);
  s[3].report = "the link of robot 3 never came up within 5 s\n";
  for (std::size_t i : {0u, 1u, 2u}) {
    s[i].exits_at = 300ms;  // stopped by the clock
    s[i].status = ExitStatus::exited(exit_code::kStoppedByOther);
  }
  FakeProcessTable table(s);
  table.clock_says_at(150ms, "robot 3 failed");
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(result.failure,
            "robot 3 (pid 103) exited with status 1: the link of robot 3 never came up within 5 s");
  // Everyone left before the launcher would have stopped them.
  EXPECT_TRUE(table.signals().empty());
}

TEST(LaunchSupervision, TheClockExitingFirstIsNamedAsSuch) {
  auto s = clock_and_three_robots();
  s[0].exits_at = 100ms;  // killed: its account never came
  s[0].status = ExitStatus::killed_by(9);
  for (std::size_t i : {1u, 2u, 3u}) {  // each agent then finds "the clock is gone"
    s[i].exits_at = milliseconds(1100 + 10 * i);
    s[i].status = ExitStatus::exited(1);
    s[i].report = "the clock is gone at step 12";
  }
  FakeProcessTable table(s);
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(result.failure, "clock (pid 100) was killed by signal 9");
}

TEST(LaunchSupervision, AClockThatStopsTheRunGivesItsReason) {
  auto s = clock_and_three_robots();
  s[0].exits_at = 100ms;
  s[0].status = ExitStatus::exited(1);
  for (std::size_t i : {1u, 2u, 3u}) {
    s[i].exits_at = 120ms;
    s[i].status = ExitStatus::exited(exit_code::kStoppedByOther);
  }
  FakeProcessTable table(s);
  table.clock_says_at(90ms, "robot 3 went silent for 1.5 s at step 7");
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(result.failure, "the clock stopped the run: robot 3 went silent for 1.5 s at step 7");
}

TEST(LaunchSupervision, AFrozenRobotIsNamedByTheClockNotByTheStoppedOnes) {
  // Robot 2 is frozen (SIGSTOP): it never exits by itself; the clock names it, the others
  // exit with "stopped by another", and the clock exits 1.
  auto s = clock_and_three_robots();
  s[0].exits_at = 400ms;
  s[0].status = ExitStatus::exited(1);
  for (std::size_t i : {1u, 3u}) {
    s[i].exits_at = 300ms;
    s[i].status = ExitStatus::exited(exit_code::kStoppedByOther);
  }
  FakeProcessTable table(s);
  table.clock_says_at(250ms, "robot 2 went silent for 1.5 s at step 20");
  const SupervisionResult result = supervise(table.children(), table, rules());
  // The clock's exit 1 comes after the consequence: it is the first failure by itself, and
  // its report says who is to blame.
  EXPECT_EQ(result.failure, "the clock stopped the run: robot 2 went silent for 1.5 s at step 20");
  // Robot 2 was stopped by the launcher after the first consequence (300 ms) + 3 s.
  ASSERT_FALSE(table.signals().empty());
  EXPECT_EQ(table.signals().front(), "TERM robot 2 at 3300 ms");
}

TEST(LaunchSupervision, AChildThatIgnoresSigtermIsKilledAndNamed) {
  auto s = clock_and_three_robots();
  s[1].exits_at = 100ms;
  s[1].status = ExitStatus::killed_by(11);
  s[3].exits_after_term.reset();  // robot 3 ignores SIGTERM
  FakeProcessTable table(s);
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(result.failure, "robot 1 (pid 101) was killed by signal 11");
  ASSERT_EQ(result.killed.size(), 1u);
  EXPECT_EQ(result.killed[0], "robot 3 (pid 103) did not stop within 5 s of SIGTERM: killed");
  // SIGTERM at 100 ms + 3 s, SIGKILL 5 s later, to robot 3 only and once.
  const std::vector<std::string> expected = {"TERM clock at 3100 ms", "TERM robot 2 at 3100 ms",
                                             "TERM robot 3 at 3100 ms", "KILL robot 3 at 8100 ms"};
  EXPECT_EQ(table.signals(), expected);
  EXPECT_FALSE(table.children()[3].running);
  EXPECT_TRUE(table.children()[3].status.signaled);
}

TEST(LaunchSupervision, TheWallTimeLimitStopsARunThatNeverEnds) {
  FakeProcessTable table(clock_and_three_robots());  // nobody exits by itself
  SupervisionRules r = rules();
  r.limit = 2s;
  const SupervisionResult result = supervise(table.children(), table, r);
  EXPECT_EQ(result.failure, "the run exceeded its wall-time limit of 2 s");
  ASSERT_FALSE(table.signals().empty());
  EXPECT_EQ(table.signals().front(), "TERM clock at 5010 ms");  // first check past 2 s, + 3 s
}

TEST(LaunchSupervision, AnInterruptIsForwardedAtOnce) {
  FakeProcessTable table(clock_and_three_robots());
  table.interrupt_at(700ms);
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(result.failure, "interrupted");
  EXPECT_EQ(launch_exit_code(result.failure), exit_code::kInterrupted);
  ASSERT_EQ(table.signals().size(), 4u);
  EXPECT_EQ(table.signals().front(), "TERM clock at 700 ms");
}

TEST(LaunchSupervision, AConsequenceAloneIsTheLastResort) {
  auto s = clock_and_three_robots();
  s[2].exits_at = 100ms;
  s[2].status = ExitStatus::exited(exit_code::kStoppedByOther);
  for (std::size_t i : {0u, 1u, 3u}) s[i].exits_at = 200ms;
  FakeProcessTable table(s);
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(result.failure, "robot 2 (pid 102) exited with status 3");
}

TEST(LaunchSupervision, ExitsAfterTheLaunchersSigtermAreConsequences) {
  // Robot 2 was stopped by another; the rest wait until the launcher's SIGTERM kills them:
  // those deaths say nothing about the cause.
  auto s = clock_and_three_robots();
  s[2].exits_at = 100ms;
  s[2].status = ExitStatus::exited(exit_code::kStoppedByOther);
  FakeProcessTable table(s);
  const SupervisionResult result = supervise(table.children(), table, rules());
  EXPECT_EQ(table.signals().size(), 3u);
  EXPECT_EQ(result.failure, "robot 2 (pid 102) exited with status 3");
}

TEST(LaunchSupervision, StopAllTerminatesThenKillsWhatIsLeft) {
  auto s = clock_and_three_robots();
  s[0].exits_at = 0ms;  // already gone
  s[2].exits_after_term.reset();
  FakeProcessTable table(s);
  const std::vector<std::string> killed = stop_all(table.children(), table, rules());
  ASSERT_EQ(killed.size(), 1u);
  EXPECT_EQ(killed[0], "robot 2 (pid 102) did not stop within 5 s of SIGTERM: killed");
  for (const SupervisedChild& c : table.children()) EXPECT_FALSE(c.running);
  EXPECT_EQ(table.signals().back(), "KILL robot 2 at 5000 ms");
}

TEST(LaunchSupervision, RunTimeLimit) {
  EXPECT_EQ(run_time_limit(0s, 20.0), std::chrono::seconds(320));  // 120 s + 10 s per s
  EXPECT_EQ(run_time_limit(45s, 20.0), std::chrono::seconds(45));
  EXPECT_EQ(run_time_limit(std::chrono::seconds(std::int64_t(1) << 40), 1.0),
            std::chrono::seconds(365 * 24 * 3600));
}

// ---- The plan

// Three two-link robots on a directed ring, one host; robot 3 optionally behind the link.
scenario::Scenario three_robots(bool link_robot_3) {
  std::string yaml = R"(name: three
time: {step: 0.001, horizon: 1.0}
controller: {alpha: 2.0, K: 15.0, Gamma: 0.01, lambda1: 4.0, lambda2: 200.0}
retraction: {center: [1.0, 0.25, 0.15]}
)";
  if (link_robot_3) yaml += "control: {mode: sampled}\n";
  yaml += "robots:\n";
  for (int id = 1; id <= 3; ++id) {
    yaml += "  - id: " + std::to_string(id) +
            "\n    links: [{mass: 1.0, length: 1.0}, {mass: 0.8, length: 0.8}]\n"
            "    q0: [0.1, -0.2]\n    ahat0: [1.0, 0.25, 0.15]\n";
    if (link_robot_3 && id == 3) yaml += "    hardware: {backend: link}\n";
  }
  yaml += "graph: {weight: 1.0, delay: 0.02, edges: [\"1 -> 2\", \"2 -> 3\", \"3 -> 1\"]}\n";
  return scenario::load_scenario_string(yaml, "three");
}

LaunchOptions local_options() {
  LaunchOptions o;
  o.scenario_file = "three.yaml";
  o.max_steps = 5000;
  o.run_id = 0x1235;
  o.window = 8;
  return o;
}

ProcessContext context_of(const scenario::Scenario& s, const RunPlan& plan) {
  ProcessContext c;
  c.program_dir = "/opt/bin";
  c.run_dir = "/runs/three.partial";
  c.parent_pid = 4242;
  c.cpu_count = 2;
  c.ports = run::ProcessPorts(s, plan.domain_id, 17000);
  return c;
}

RunPlan plan_of(const LaunchOptions& o, const scenario::Scenario& s) {
  std::variant<RunPlan, PlanRefusal> planned = plan_run(o, s, 0x777);
  if (const PlanRefusal* refused = std::get_if<PlanRefusal>(&planned))
    ADD_FAILURE() << refused->message;
  return std::get<RunPlan>(planned);
}

std::vector<std::string> common_arguments(const RunPlan& plan) {
  return {"--run-id",
          std::to_string(0x1235),
          "--domain",
          std::to_string(1 + 0x1235 % 220),
          "--window",
          "8",
          "--discovery-timeout",
          std::to_string(plan.timeouts.discovery.count() / 1000.0),
          "--stall-timeout",
          std::to_string(plan.timeouts.stall.count() / 1000.0),
          "--max-steps",
          "5000",
          "--parent-pid",
          "4242"};
}

std::vector<std::string> joined(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

TEST(LaunchPlan, ALocalRunOfThreeRobotsIsTheClockAndThreeAgents) {
  const scenario::Scenario s = three_robots(false);
  const LaunchOptions o = local_options();
  const RunPlan plan = plan_of(o, s);
  EXPECT_FALSE(plan.multi_host);
  EXPECT_TRUE(plan.runs_clock);
  EXPECT_EQ(plan.robots, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(plan.run_id, 0x1235u);
  EXPECT_EQ(plan.domain_id, 1 + 0x1235u % 220);
  EXPECT_EQ(plan.network.tag, "consensus-0000000000001235");
  EXPECT_FALSE(plan.secure);

  const std::vector<PlannedProcess> p = plan_processes(o, s, plan, context_of(s, plan));
  ASSERT_EQ(p.size(), 4u);
  const std::vector<std::string> common = common_arguments(plan);
  EXPECT_EQ(p[0].kind, PlannedProcess::Kind::Clock);
  EXPECT_EQ(p[0].name, "clock");
  EXPECT_EQ(p[0].config_file, "/runs/three.partial/dds-clock.xml");
  EXPECT_EQ(p[0].argv, joined({"/opt/bin/consensus-clock", "three.yaml", "--report-fd", "3",
                               "--dds-config", "/runs/three.partial/dds-clock.xml"},
                              common));
  EXPECT_TRUE(p[0].report_pipe);
  EXPECT_FALSE(p[0].link_key_pipe);
  for (int id = 1; id <= 3; ++id) {
    const PlannedProcess& agent = p[std::size_t(id)];
    const std::string n = std::to_string(id);
    EXPECT_EQ(agent.kind, PlannedProcess::Kind::Agent);
    EXPECT_EQ(agent.robot_id, id);
    EXPECT_EQ(agent.name, "robot " + n);
    EXPECT_EQ(agent.config_file, "/runs/three.partial/dds-robot-" + n + ".xml");
    EXPECT_EQ(
        agent.argv,
        joined({"/opt/bin/consensus-agent", "three.yaml", "--id", n, "--out", "/runs/three.partial",
                "--dds-config", "/runs/three.partial/dds-robot-" + n + ".xml", "--report-fd", "3"},
               common));
    EXPECT_TRUE(agent.report_pipe);
    EXPECT_FALSE(agent.link_key_pipe);
    EXPECT_FALSE(agent.robot_address_argument);
    // Its own config: the run's tag, and its fixed discovery port (slot id: 17000 + 2 id).
    EXPECT_NE(agent.config_text.find("consensus-0000000000001235"), std::string::npos);
    EXPECT_NE(agent.config_text.find(std::to_string(17000 + 2 * id)), std::string::npos);
  }
}

TEST(LaunchPlan, ALinkRobotGetsAStandInAndItsKeyOnlyOverDescriptors) {
  const scenario::Scenario s = three_robots(true);
  LaunchOptions o = local_options();
  o.realtime = true;
  o.pin_cpus = true;
  const RunPlan plan = plan_of(o, s);
  const std::vector<PlannedProcess> p = plan_processes(o, s, plan, context_of(s, plan));
  ASSERT_EQ(p.size(), 5u);  // clock, consensus-robot 3, robots 1..3
  EXPECT_EQ(p[0].argv[6], "--realtime");
  const PlannedProcess& box = p[1];
  EXPECT_EQ(box.kind, PlannedProcess::Kind::RobotStandIn);
  EXPECT_EQ(box.name, "consensus-robot 3");
  EXPECT_EQ(box.argv, (std::vector<std::string>{
                          "/opt/bin/consensus-robot", "three.yaml", "--id", "3", "--key-fd", "4",
                          "--port-fd", "5", "--counters", "/runs/three.partial/robot_3_link.json",
                          "--parent-pid", "4242", "--max-steps", "5000", "--free-run"}));
  EXPECT_TRUE(box.link_key_pipe);
  EXPECT_TRUE(box.port_pipe);
  EXPECT_TRUE(box.config_file.empty());
  const PlannedProcess& agent3 = p[4];
  ASSERT_TRUE(agent3.robot_address_argument);
  EXPECT_EQ(agent3.argv[*agent3.robot_address_argument - 1], "--robot-address");
  EXPECT_TRUE(agent3.link_key_pipe);
  const std::vector<std::string> tail(agent3.argv.begin() + 8, agent3.argv.begin() + 17);
  EXPECT_EQ(tail, (std::vector<std::string>{"--robot-address", "", "--link-key-fd", "4",
                                            "--report-fd", "3", "--realtime", "--cpu", "0"}));
  // Pinned round robin over the 2 CPUs in agent order.
  EXPECT_EQ(p[2].argv[std::size_t(std::find(p[2].argv.begin(), p[2].argv.end(), "--cpu") -
                                  p[2].argv.begin()) +
                      1],
            "0");
  EXPECT_EQ(p[3].argv[std::size_t(std::find(p[3].argv.begin(), p[3].argv.end(), "--cpu") -
                                  p[3].argv.begin()) +
                      1],
            "1");
  // No argument of any process carries key material: only descriptor numbers name keys.
  for (const PlannedProcess& process : p)
    for (const std::string& a : process.argv) {
      EXPECT_EQ(a.find("key="), std::string::npos) << a;
      EXPECT_LT(a.size(), 60u) << process.name << ": " << a;
    }
}

TEST(LaunchPlan, AHostOfATwoHostRunRunsOnlyItsOwnRobots) {
  std::ifstream in(std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/two-hosts.yaml");
  std::stringstream text;
  text << in.rdbuf();
  const scenario::Scenario s = scenario::load_scenario_string(text.str(), "two-hosts");
  LaunchOptions o = local_options();
  o.host = "lab-b";
  const RunPlan plan = plan_of(o, s);
  EXPECT_TRUE(plan.multi_host);
  EXPECT_FALSE(plan.runs_clock);  // the clock is lab-a's
  EXPECT_EQ(plan.robots, (std::vector<int>{4, 5, 6}));
  EXPECT_EQ(plan.network.network_interface, "10.213.7.2");
  EXPECT_EQ(plan.network.peers, (std::vector<std::string>{"10.213.7.1", "10.213.7.2"}));
  const std::vector<PlannedProcess> p = plan_processes(o, s, plan, context_of(s, plan));
  ASSERT_EQ(p.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(p[i].kind, PlannedProcess::Kind::Agent);
    EXPECT_EQ(p[i].robot_id, int(4 + i));
  }
  // Without a shared run id the hosts could not find each other, and two launches would meet.
  o.run_id = 0;
  auto refused = plan_run(o, s, 0x777);
  ASSERT_TRUE(std::holds_alternative<PlanRefusal>(refused));
  EXPECT_NE(std::get<PlanRefusal>(refused).message.find("needs --run-id ID"), std::string::npos);
  // Real time over hosts started by hand: refused, their clock offsets are unmeasured.
  o = local_options();
  o.host = "lab-a";
  o.realtime = true;
  refused = plan_run(o, s, 0x777);
  ASSERT_TRUE(std::holds_alternative<PlanRefusal>(refused));
  EXPECT_NE(std::get<PlanRefusal>(refused).message.find("real time over hosts started by hand"),
            std::string::npos);
}

TEST(LaunchPlan, RefusalsNameWhatIsMissing) {
  const scenario::Scenario s = three_robots(false);
  LaunchOptions o = local_options();
  o.host = "lab-z";
  auto planned = plan_run(o, s, 1);
  ASSERT_TRUE(std::holds_alternative<PlanRefusal>(planned));
  EXPECT_EQ(std::get<PlanRefusal>(planned).exit_code, exit_code::kBadInput);
  EXPECT_EQ(std::get<PlanRefusal>(planned).message,
            "consensus-launch: host 'lab-z' is not in the scenario's hosts");
  // A local run given no id takes the random one.
  o = local_options();
  o.run_id = 0;
  EXPECT_EQ(std::get<RunPlan>(plan_run(o, s, 0x777)).run_id, 0x777u);
}

}  // namespace
}  // namespace consensus::launcher

namespace consensus::launcher {
namespace {

// ---- Starting the plan

TEST(LaunchStart, AnAgentGetsTheAddressItsConsensusRobotReported) {
  const scenario::Scenario s = three_robots(true);
  const LaunchOptions o = local_options();
  const RunPlan plan = plan_of(o, s);
  const std::vector<PlannedProcess> p = plan_processes(o, s, plan, context_of(s, plan));
  FakeProcessTable table({});
  table.robot_reports(3, "127.0.0.1:40123");
  std::vector<std::string> killed;
  start_all(p, table.children(), table, rules(), killed);
  ASSERT_EQ(table.started().size(), 5u);
  const std::vector<std::string>& agent3 = table.started()[4];
  EXPECT_EQ(agent3[*p[4].robot_address_argument], "127.0.0.1:40123");
  EXPECT_EQ(table.started()[1], p[1].argv);  // the consensus-robot as planned
  EXPECT_TRUE(table.signals().empty());
  EXPECT_TRUE(killed.empty());
}

TEST(LaunchStart, NothingOutlivesAFailedStart) {
  const scenario::Scenario s = three_robots(false);
  const LaunchOptions o = local_options();
  const RunPlan plan = plan_of(o, s);
  const std::vector<PlannedProcess> p = plan_processes(o, s, plan, context_of(s, plan));
  FakeProcessTable table({});
  table.refuse_start("robot 2",
                     "cannot start robot 2: Resource temporarily unavailable (EAGAIN), program x");
  std::vector<std::string> killed;
  try {
    start_all(p, table.children(), table, rules(), killed);
    ADD_FAILURE() << "a refused start did not throw";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(),
                 "cannot start robot 2: Resource temporarily unavailable (EAGAIN), program x; "
                 "stopped the 2 process(es) already started");
  }
  EXPECT_EQ(table.started().size(), 2u);  // the clock and robot 1; robot 3 never started
  const std::vector<std::string> expected = {"TERM clock at 0 ms", "TERM robot 1 at 0 ms"};
  EXPECT_EQ(table.signals(), expected);
  for (const SupervisedChild& c : table.children()) EXPECT_FALSE(c.running);
}

TEST(LaunchStart, AConsensusRobotThatNeverReportsStopsTheStart) {
  const scenario::Scenario s = three_robots(true);
  const LaunchOptions o = local_options();
  const RunPlan plan = plan_of(o, s);
  const std::vector<PlannedProcess> p = plan_processes(o, s, plan, context_of(s, plan));
  FakeProcessTable table({});  // robot 3's consensus-robot reports nothing
  std::vector<std::string> killed;
  EXPECT_THROW(
      {
        try {
          start_all(p, table.children(), table, rules(), killed);
        } catch (const std::runtime_error& e) {
          EXPECT_STREQ(e.what(),
                       "consensus-robot 3 reported no port within 10 s; stopped the 2 process(es) "
                       "already started");
          throw;
        }
      },
      std::runtime_error);
  EXPECT_EQ(table.started().size(), 2u);  // no agent started without its robot
}

}  // namespace
}  // namespace consensus::launcher
