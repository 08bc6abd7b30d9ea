// Stepper (lockstep) over fake transports, without processes or DDS: the rows it produces equal
// the reference simulator's bit for bit whatever the grant window; it never steps beyond a
// grant, waits for exactly the samples a step reads, ends the run naming a forged, duplicated
// or out-of-range sample, a stopped clock, a stop order and a stall by their causes.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <stdexcept>
#include <thread>

#include "consensus/process/stepper.hpp"
#include "consensus/run/process.hpp"
#include "consensus/sim/simulator.hpp"
#include "fake_transport.hpp"

namespace consensus::process {
namespace {

using namespace std::chrono_literals;
using testing::FakeMessage;
using testing::FakeNetwork;
using testing::FakeTransport;
using testing::TempDir;

// Every robot of `scenario` as a Stepper in its own thread over one FakeNetwork with the
// clock's window `window`; returns the outcomes by robot id.
std::map<int, Outcome> run_network(const scenario::Scenario& scenario, std::int64_t window,
                                   const std::string& out_dir, FakeNetwork& network) {
  std::vector<method::Agent> agents;
  for (const auto& robot : scenario.robots)
    agents.push_back(testing::make_test_agent(scenario, robot.id));
  std::vector<std::unique_ptr<Stepper>> steppers;
  for (std::size_t i = 0; i < agents.size(); ++i)
    steppers.push_back(std::make_unique<Stepper>(scenario, agents[i].id(), agents[i], nullptr,
                                                 network.transport(agents[i].id()),
                                                 testing::test_settings(out_dir, window)));
  std::map<int, Outcome> outcomes;
  std::mutex mutex;
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < steppers.size(); ++i)
    threads.emplace_back([&, i] {
      const Outcome outcome = steppers[i]->run();
      std::lock_guard<std::mutex> lock(mutex);
      outcomes[agents[i].id()] = outcome;
    });
  // The clock's first grant once every robot said it is ready.
  for (const auto& robot : scenario.robots)
    while (network.transport(robot.id).hellos().size() < 2) std::this_thread::sleep_for(1ms);
  network.start();
  for (auto& t : threads) t.join();
  return outcomes;
}

void expect_reference_rows(const scenario::Scenario& scenario, const std::string& out_dir,
                           const std::string& what) {
  TempDir reference;
  const sim::SimulationOutcome sim = sim::simulate(scenario, reference.path());
  ASSERT_TRUE(sim.failure.empty()) << sim.failure;
  for (const auto& robot : scenario.robots) {
    const std::string name = run::robot_csv_name(robot.id);
    const std::string expected = testing::file_text(reference.path() + "/" + name);
    ASSERT_GT(expected.size(), 1000u);  // a real trajectory, not an empty file
    EXPECT_TRUE(testing::file_text(out_dir + "/" + name) == expected)
        << what << ": " << name << " differs from the reference simulator's";
  }
}

TEST(Stepper, SixRobotsEqualTheReferenceSimulatorBitForBit) {
  const scenario::Scenario continuous = testing::case2(0.3), sampled = testing::case2(0.3, true);
  const std::int64_t automatic = run::resolve_window(continuous, 0);
  const std::vector<std::pair<const scenario::Scenario*, std::int64_t>> runs = {
      {&continuous, 1}, {&continuous, 7}, {&continuous, automatic}, {&sampled, automatic}};
  for (const auto& [scenario_ptr, window] : runs) {
    const scenario::Scenario& scenario = *scenario_ptr;
    const std::string what = std::string(&scenario == &sampled ? "sampled" : "continuous") +
                             ", window " + std::to_string(window);
    TempDir out;
    FakeNetwork network(scenario, window);
    const auto outcomes = run_network(scenario, window, out.path(), network);
    for (const auto& [id, outcome] : outcomes) {
      EXPECT_EQ(outcome.exit_code, exit_code::kSuccess)
          << what << ": robot " << id << ": " << outcome.failure;
      EXPECT_EQ(outcome.failure, "");
      const auto reports = network.transport(id).reports();
      ASSERT_FALSE(reports.empty());
      EXPECT_EQ(reports.back().status, ProgressStatus::Done);
      EXPECT_EQ(reports.back().completed_step, scenario.steps);
    }
    expect_reference_rows(scenario, out.path(), what);
    // Every sample 0..K crossed every edge exactly once, in order, in batches of at most the
    // edge's size (a full batch is sent at once, the rest at grants and the horizon).
    for (std::size_t e = 0; e < scenario.edges.size(); ++e) {
      const auto& edge = scenario.edges[e];
      const std::int32_t batch = run::sample_batches(scenario)[e];
      std::int64_t next = 0;
      for (const FakeMessage& m : network.transcript(edge.from, edge.to)) {
        EXPECT_EQ(m.robot, edge.from);
        EXPECT_EQ(m.first_step, next);
        EXPECT_LE(m.count, batch);
        next = m.first_step + m.count;
      }
      EXPECT_EQ(next, scenario.steps + 1) << what << ": " << edge.from << " -> " << edge.to;
    }
  }
}

// One robot of case 2 (robot 2: in-edge from robot 1, out-edges to 3 and 6) alone, its
// in-neighbour played by the test.
struct LoneRobot {
  explicit LoneRobot(const scenario::Scenario& s, std::int64_t window = 1000, long parent_pid = 0,
                     bool secure = false)
      : scenario(s),
        agent(testing::make_test_agent(scenario, 2)),
        transport(scenario, 2),
        stepper(scenario, 2, agent, nullptr, transport,
                settings(out.path(), window, parent_pid, secure)) {}
  static RunSettings settings(const std::string& dir, std::int64_t window, long parent_pid,
                              bool secure) {
    RunSettings s = testing::test_settings(dir, window);
    s.parent_pid = parent_pid;
    s.secure = secure;
    return s;
  }
  /// Runs the stepper in a thread; finish() joins it.
  void start() {
    thread = std::thread([this] { outcome = stepper.run(); });
    while (transport.hellos().size() < 2) std::this_thread::sleep_for(1ms);
  }
  Outcome finish() {
    thread.join();
    return outcome;
  }
  /// Samples of robot 1 from `first` on.
  void samples(std::int64_t first, std::int32_t count) {
    transport.inject(1, FakeMessage::constant(1, first, count, 2));
  }
  /// Waits until the agent's step stays put for a while; returns it.
  std::int64_t settled_step() {
    std::int64_t last = -1;
    for (int still = 0; still < 5;) {
      std::this_thread::sleep_for(5ms);
      const std::int64_t k = agent.step_index();
      still = k == last ? still + 1 : 0;
      last = k;
    }
    return last;
  }
  ~LoneRobot() {
    if (thread.joinable()) thread.join();
  }

  TempDir out;
  scenario::Scenario scenario;
  method::Agent agent;
  FakeTransport transport;
  Stepper stepper;
  std::thread thread;
  Outcome outcome;
};

TEST(Stepper, StepsExactlyAsFarAsTheGrantAndTheSamplesAllow) {
  LoneRobot robot(testing::case2(0.3));
  robot.start();
  robot.samples(0, 1);
  EXPECT_EQ(robot.settled_step(), 0);  // no grant yet: not even sample 0 is sent
  EXPECT_TRUE(robot.transport.sent_to(3).empty());
  robot.transport.grant(50);
  // Delay 20 steps: steps 0..19 read the initial history (sample 0), step 20 needs sample 1.
  EXPECT_EQ(robot.settled_step(), 20);
  EXPECT_EQ(robot.agent.queue(1).newest_needed(20), 1);
  robot.samples(1, 100);  // samples up to 100: the grant is the limit now
  EXPECT_EQ(robot.settled_step(), 50);
  // Paused by the grant, every batch held back is sent (a neighbour may wait for it).
  const auto sent = robot.transport.sent_to(3);
  ASSERT_FALSE(sent.empty());
  EXPECT_EQ(sent.back().first_step + sent.back().count, 51);
  robot.transport.grant(robot.scenario.steps);
  robot.samples(101, std::int32_t(robot.scenario.steps - 100));
  robot.transport.stop_when_done(true);
  const Outcome outcome = robot.finish();
  EXPECT_EQ(outcome.exit_code, exit_code::kSuccess) << outcome.failure;
  EXPECT_EQ(robot.agent.step_index(), robot.scenario.steps);
}

TEST(Stepper, ReportsProgressAtTheWindowsQuarterAndAtTheGrant) {
  LoneRobot robot(testing::case2(0.3), 40);
  robot.start();
  robot.samples(0, std::int32_t(robot.scenario.steps + 1));
  robot.transport.grant(70);
  EXPECT_EQ(robot.settled_step(), 70);
  std::vector<std::int64_t> steps;
  for (const auto& r : robot.transport.reports())
    if (r.completed_step > 0) steps.push_back(r.completed_step);
  // Every window / 4 = 10 steps, and the granted step; heartbeats may repeat a step.
  steps.erase(std::unique(steps.begin(), steps.end()), steps.end());
  EXPECT_EQ(steps, (std::vector<std::int64_t>{10, 20, 30, 40, 50, 60, 70}));
  robot.transport.stop(false, "\"test over\"");
  robot.finish();
}

// The failure of a run whose in-neighbour sends `bad` after `good` samples from step 0.
Outcome run_with_forged(FakeMessage bad, std::int32_t good = 5) {
  LoneRobot robot(testing::case2(0.3));
  robot.start();
  robot.transport.grant(robot.scenario.steps);
  robot.samples(0, good);
  robot.transport.inject(1, std::move(bad));
  return robot.finish();
}

TEST(Stepper, EndsTheRunNamingADuplicatedSample) {
  const Outcome o = run_with_forged(FakeMessage::constant(1, 4, 1, 2));
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_EQ(o.failure,
            "robot 2: malformed sample message from robot 1 at step 4: the stream is at step 5 (a "
            "repeated or forged sample)");
}

TEST(Stepper, EndsTheRunNamingAForgedSender) {
  const Outcome o = run_with_forged(FakeMessage::constant(4, 5, 1, 2));
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_EQ(o.failure,
            "robot 2: malformed sample message from robot 4 at step 5 on the stream of robot 1");
}

TEST(Stepper, EndsTheRunNamingAGapOrASampleBeyondTheHorizon) {
  Outcome o = run_with_forged(FakeMessage::constant(1, 9, 1, 2));
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_NE(o.failure.find("the stream is at step 5 (samples missing, or forged ahead)"),
            std::string::npos)
      << o.failure;
  o = run_with_forged(FakeMessage::constant(1, 5, 400, 2));  // the horizon is step 300
  EXPECT_NE(o.failure.find("at step 5: 400 samples reach beyond the horizon 300"),
            std::string::npos)
      << o.failure;
}

TEST(Stepper, StallsNamingTheMissingSample) {
  LoneRobot robot(testing::case2(0.3));
  robot.start();
  robot.transport.grant(robot.scenario.steps);
  robot.samples(0, 31);
  const auto t0 = std::chrono::steady_clock::now();
  const Outcome o = robot.finish();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);  // the stall timeout is 0.3 s
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_EQ(robot.agent.step_index(), 50);  // step 50 reads sample 31
  EXPECT_EQ(o.failure,
            "robot 2: no progress for 0.3 s at step 50: waiting for sample 31 of robot 1 (newest "
            "30)");
}

TEST(Stepper, StallsNamingAMissingGrantAndAnAbsentClock) {
  LoneRobot robot(testing::case2(0.3));
  robot.transport.set_clock_present(false);  // no clock ever appeared
  robot.start();
  robot.samples(0, 10);
  const Outcome o = robot.finish();
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_EQ(o.failure,
            "robot 2: no progress for 0.3 s at step 0: waiting for a grant beyond step 0 (no clock "
            "has appeared)");
}

TEST(Stepper, StallsNamingAnOutNeighbourThatAcknowledgesNothing) {
  // Its launcher "died" (pid 1 is not its parent): a failed robot then does not wait
  // kFailureFlushLimit for acks that cannot come, which keeps this test short.
  LoneRobot robot(testing::case2(0.3), 1000, 1);
  robot.transport.set_history_full(6, true);
  robot.start();
  robot.transport.grant(robot.scenario.steps);
  robot.samples(0, std::int32_t(robot.scenario.steps + 1));
  const Outcome o = robot.finish();
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_NE(o.failure.find("out-neighbour robot 6 acknowledges no samples"), std::string::npos)
      << o.failure;
  // It stopped at the first full batch of that edge: nothing beyond it was computed.
  EXPECT_LE(robot.agent.step_index(), run::sample_batch(robot.scenario, 2, 6));
}

TEST(Stepper, NamesAStoppedClockAsSuchWithinHalfAHeartbeat) {
  LoneRobot robot(testing::case2(0.3));
  robot.start();
  robot.transport.grant(robot.scenario.steps);
  robot.samples(0, 41);
  EXPECT_EQ(robot.settled_step(), 60);
  const auto gone = std::chrono::steady_clock::now();
  robot.transport.set_clock_present(false);
  const Outcome o = robot.finish();
  // The main thread looks every heartbeat / 2 = 20 ms; the stall timeout (0.3 s) must not be
  // what ends it.
  EXPECT_LT(std::chrono::steady_clock::now() - gone, 250ms);
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_EQ(o.failure, "robot 2: the clock is gone at step 60 (it left without stopping the run)");
}

TEST(Stepper, ASecureRunToleratesAClockMatchedAgainWithinTheGrace) {
  LoneRobot robot(testing::case2(0.3), 1000, 0, true);
  robot.start();
  robot.transport.grant(robot.scenario.steps);
  robot.samples(0, 41);
  EXPECT_EQ(robot.settled_step(), 60);
  robot.transport.set_clock_present(false);  // a security handshake redone (timing.hpp)
  std::this_thread::sleep_for(100ms);        // five of the main thread's looks
  robot.transport.set_clock_present(true);
  robot.samples(41, std::int32_t(robot.scenario.steps - 40));
  robot.transport.stop_when_done(true);
  const Outcome o = robot.finish();
  EXPECT_EQ(o.exit_code, exit_code::kSuccess) << o.failure;
}

TEST(Stepper, AtTheHorizonWaitsForTheStopOrForTheClockToLeave) {
  for (const bool clock_leaves : {false, true}) {
    LoneRobot robot(testing::case2(0.3));
    robot.start();
    robot.transport.grant(robot.scenario.steps);
    robot.samples(0, std::int32_t(robot.scenario.steps + 1));
    // No stop comes: the robot leaves after the stall timeout (0.3 s), or at once once the
    // clock is gone; either way its run succeeded and its files are complete.
    while (robot.transport.reports().empty() ||
           robot.transport.reports().back().status != ProgressStatus::Done)
      std::this_thread::sleep_for(1ms);
    const auto done = std::chrono::steady_clock::now();
    if (clock_leaves) robot.transport.set_clock_present(false);
    const Outcome o = robot.finish();
    const auto waited = std::chrono::steady_clock::now() - done;
    EXPECT_EQ(o.exit_code, exit_code::kSuccess) << o.failure;
    if (clock_leaves)
      EXPECT_LT(waited, 200ms);
    else
      EXPECT_GE(waited, 250ms);
    EXPECT_EQ(robot.transport.reports().back().completed_step, robot.scenario.steps);
    const std::string rows = testing::file_text(robot.out.path() + "/robot_2.csv");
    EXPECT_EQ(std::count(rows.begin(), rows.end(), '\n'),
              run::expected_csv_rows(robot.scenario) + 1);
  }
}

TEST(Stepper, ObeysTheClocksStopOrder) {
  LoneRobot robot(testing::case2(0.3));
  robot.start();
  robot.transport.grant(robot.scenario.steps);
  robot.samples(0, 11);
  EXPECT_EQ(robot.settled_step(), 30);
  robot.transport.stop(false, "\"robot 5 failed\"");
  const Outcome o = robot.finish();
  EXPECT_EQ(o.exit_code, exit_code::kStoppedByOther);
  EXPECT_EQ(o.failure, "robot 2: stopped by the clock: \"robot 5 failed\"");
  EXPECT_EQ(robot.transport.reports().back().status, ProgressStatus::Failed);
  // The files of a failed run say how far it got.
  EXPECT_NE(testing::file_text(robot.out.path() + "/robot_2.json").find("stopped by the clock"),
            std::string::npos);
}

TEST(Stepper, EndsTheRunAfterAFewMalformedGrantsAndARealTimeGrant) {
  {
    LoneRobot robot(testing::case2(0.3));
    robot.start();
    for (int i = 0; i < 3; ++i) robot.transport.malformed_grant("malformed grant: until step -1");
    const Outcome o = robot.finish();
    EXPECT_EQ(o.exit_code, exit_code::kFailure);
    EXPECT_EQ(o.failure,
              "robot 2: 3 malformed messages from the clock, the last: malformed grant: until step "
              "-1");
  }
  LoneRobot robot(testing::case2(0.3));
  robot.start();
  robot.transport.grant(10, 123456789);
  const Outcome o = robot.finish();
  EXPECT_EQ(o.failure,
            "robot 2: runs in lockstep, the clock in real time (start both with or both without "
            "--realtime)");
}

TEST(Stepper, NamesWhatDiscoveryLacks) {
  TempDir out;
  const scenario::Scenario scenario = testing::case2(0.3);
  method::Agent agent = testing::make_test_agent(scenario, 2);
  FakeTransport transport(scenario, 2);
  transport.set_unmatched("no sample reader of robot 6");
  Stepper stepper(scenario, 2, agent, nullptr, transport, testing::test_settings(out.path(), 10));
  const Outcome o = stepper.run();
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_EQ(o.failure, "robot 2: discovery timed out after 0.3 s: no sample reader of robot 6");
  EXPECT_EQ(transport.hellos(), std::vector<bool>{false});  // never said it was ready
  EXPECT_FALSE(transport.listening());
}

TEST(Stepper, AnInterruptEndsTheRunAsInterrupted) {
  LoneRobot robot(testing::case2(0.3));
  robot.start();
  run::stop_requested = true;
  const Outcome o = robot.finish();
  run::stop_requested = false;
  EXPECT_EQ(o.exit_code, exit_code::kInterrupted);
  EXPECT_EQ(o.failure, "robot 2: interrupted");
}

// What the transport throws reaches the launcher naming this robot exactly once: an Error
// about this robot as it is (DdsTransport's intruders and malformed messages are such), an
// Error about another robot and any other exception after this robot's name.
TEST(Stepper, ATransportsFailureNamesTheRobotExactlyOnce) {
  const auto failure_of = [](std::function<void()> thrower) {
    LoneRobot robot(testing::case2(0.3));
    robot.transport.fail_takes(std::move(thrower));
    robot.start();
    robot.transport.grant(robot.scenario.steps);
    robot.samples(0, 5);
    return robot.finish();
  };
  const auto intruder = [] {
    throw error::Error(error::Kind::Failure, "another process is publishing as robot 1",
                       error::Context{2, {}, {}});
  };
  const auto dds_fault = [] { throw std::runtime_error("dds_take: out of resources"); };
  const auto about_robot_1 = [] { throw method::RobotFailure(1, "link", "sent no state"); };
  const auto about_robot_2 = [] { throw method::RobotFailure(2, "link", "sent no state"); };
  const std::pair<std::function<void()>, std::string> cases[] = {
      {intruder, "robot 2: another process is publishing as robot 1"},
      {dds_fault, "robot 2: dds_take: out of resources"},
      {about_robot_1, "robot 2: robot 1 (link): sent no state"},
      {about_robot_2, "robot 2 (link): sent no state"},
  };
  for (const auto& [thrower, expected] : cases) {
    const Outcome o = failure_of(thrower);
    EXPECT_EQ(o.exit_code, exit_code::kFailure);
    EXPECT_EQ(o.failure, expected);
  }
}

// Every other way a run fails (the tests above) says "robot 2" once, at the start.
TEST(Stepper, EveryFailureKindNamesTheRobotOnce) {
  std::vector<std::string> failures = {
      run_with_forged(FakeMessage::constant(1, 4, 1, 2)).failure,    // duplicated
      run_with_forged(FakeMessage::constant(4, 5, 1, 2)).failure,    // forged sender
      run_with_forged(FakeMessage::constant(1, 9, 1, 2)).failure,    // gap
      run_with_forged(FakeMessage::constant(1, 5, 400, 2)).failure,  // beyond the horizon
  };
  {
    LoneRobot robot(testing::case2(0.3));  // the stall timeout
    robot.start();
    robot.transport.grant(robot.scenario.steps);
    failures.push_back(robot.finish().failure);
  }
  {
    LoneRobot robot(testing::case2(0.3));  // the clock's stop
    robot.start();
    robot.transport.stop(false, "\"robot 5 failed\"");
    failures.push_back(robot.finish().failure);
  }
  {
    LoneRobot robot(testing::case2(0.3));  // the clock is gone
    robot.start();
    robot.transport.grant(robot.scenario.steps);
    robot.transport.set_clock_present(false);
    failures.push_back(robot.finish().failure);
  }
  for (const std::string& failure : failures) {
    EXPECT_EQ(failure.rfind("robot 2: ", 0), 0u) << failure;
    EXPECT_EQ(failure.find("robot 2", 1), std::string::npos) << failure;
  }
}

TEST(Stepper, RefusesAnAgentOfAnotherRobot) {
  TempDir out;
  const scenario::Scenario scenario = testing::case2(0.3);
  method::Agent agent = testing::make_test_agent(scenario, 3);  // in-neighbours 2 and 5, not 1
  FakeTransport transport(scenario, 2);
  EXPECT_THROW(
      Stepper(scenario, 2, agent, nullptr, transport, testing::test_settings(out.path(), 10)),
      std::logic_error);
}

}  // namespace
}  // namespace consensus::process
