// Pacer (real time) over a fake transport and a virtual clock, without processes or DDS: with
// every sample in time its rows equal the reference simulator's bit for bit; a late sample is
// counted on its edge and changes the rows from exactly the cycle that lacked it; a missing
// initial sample, a stopped clock, a lockstep clock and forged samples end the run named.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <thread>

#include "consensus/process/pacer.hpp"
#include "consensus/process/stepper.hpp"
#include "consensus/sim/simulator.hpp"
#include "fake_transport.hpp"

namespace consensus::process {
namespace {

using namespace std::chrono_literals;
using testing::FakeMessage;
using testing::FakeNetwork;
using testing::FakeTimebase;
using testing::FakeTransport;
using testing::TempDir;

constexpr std::int64_t kStart = 10'000'000'000;  // the clock's start instant [ns, virtual]
constexpr std::int64_t kPeriod = 1'000'000;      // case 2's step, 1 ms

// Robot 1's samples in sampled case 2, one message per sample as a real-time sender sends
// them: the lockstep run of all six robots over fake transports gives them.
std::vector<FakeMessage> robot1_samples(const scenario::Scenario& scenario) {
  FakeNetwork network(scenario, 1000);
  std::vector<method::Agent> agents;
  for (const auto& robot : scenario.robots)
    agents.push_back(testing::make_test_agent(scenario, robot.id));
  TempDir out;
  std::vector<std::unique_ptr<Stepper>> steppers;
  for (auto& agent : agents)
    steppers.push_back(std::make_unique<Stepper>(scenario, agent.id(), agent, nullptr,
                                                 network.transport(agent.id()),
                                                 testing::test_settings(out.path(), 1000)));
  std::vector<std::thread> threads;
  for (auto& s : steppers) threads.emplace_back([&s] { s->run(); });
  for (const auto& robot : scenario.robots)
    while (network.transport(robot.id).hellos().size() < 2) std::this_thread::sleep_for(1ms);
  network.start();
  for (auto& t : threads) t.join();
  std::vector<FakeMessage> samples;
  for (const FakeMessage& m : network.transcript(1, 2))
    for (std::int32_t i = 0; i < m.count; ++i) {
      const std::size_t at = std::size_t(i) * 2;
      FakeMessage one;
      one.robot = 1;
      one.first_step = m.first_step + i;
      one.count = 1;
      one.q.assign(m.q.begin() + at, m.q.begin() + at + 2);
      one.vhat.assign(m.vhat.begin() + at, m.vhat.begin() + at + 2);
      one.qdot_r.assign(m.qdot_r.begin() + at, m.qdot_r.begin() + at + 2);
      samples.push_back(std::move(one));
    }
  return samples;
}

// Robot 2 of sampled case 2 (in-edge 1 -> 2, delay 20 steps) as a Pacer on a virtual clock;
// robot 1's messages arrive when the script says, in order (a reliable stream: a late one
// holds up those behind it).
struct PacedRobot {
  explicit PacedRobot(const scenario::Scenario& s)
      : scenario(s),
        agent(testing::make_test_agent(scenario, 2)),
        transport(scenario, 2),
        time(kStart - 5 * kPeriod),
        pacer(scenario, 2, agent, nullptr, transport, testing::test_settings(out.path(), 1000),
              time, realtime::HostGrant{}) {
    transport.stop_when_done(true);
    time.at_time = [this](std::int64_t now) {
      while (next < script.size() && script[next].first <= now)
        transport.inject(1, script[next++].second);
      if (at_time) at_time(now);
      transport.pump();  // what arrived by `now` reaches the pacer, stamped `now`
    };
  }
  /// Sample j of `samples` arrives at start + j T + `latency` (sample 0 before the start), or
  /// later if one before it is late.
  void arrive(const std::vector<FakeMessage>& samples, std::int64_t latency,
              const std::map<std::int64_t, std::int64_t>& extra = {}) {
    std::int64_t last = 0;
    for (const auto& m : samples) {
      const std::int64_t j = m.first_step;
      std::int64_t at = j == 0 ? kStart - 2 * kPeriod : kStart + j * kPeriod + latency;
      if (auto it = extra.find(j); it != extra.end()) at += it->second;
      last = std::max(last, at);
      script.emplace_back(last, m);
    }
  }
  Outcome run() { return pacer.run(); }

  TempDir out;
  scenario::Scenario scenario;
  method::Agent agent;
  FakeTransport transport;
  FakeTimebase time;
  Pacer pacer;
  std::vector<std::pair<std::int64_t, FakeMessage>> script;
  std::size_t next = 0;
  std::function<void(std::int64_t)> at_time;
};

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

class PacerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scenario_ = new scenario::Scenario(testing::case2(0.3, true));
    samples_ = new std::vector<FakeMessage>(robot1_samples(*scenario_));
    reference_ = new TempDir;
    const sim::SimulationOutcome sim = sim::simulate(*scenario_, reference_->path());
    ASSERT_TRUE(sim.failure.empty()) << sim.failure;
  }
  static void TearDownTestSuite() {
    delete reference_;
    delete samples_;
    delete scenario_;
  }
  static std::string reference_rows() {
    return testing::file_text(reference_->path() + "/" + run::robot_csv_name(2));
  }
  static scenario::Scenario* scenario_;
  static std::vector<FakeMessage>* samples_;
  static TempDir* reference_;
};
scenario::Scenario* PacerTest::scenario_ = nullptr;
std::vector<FakeMessage>* PacerTest::samples_ = nullptr;
TempDir* PacerTest::reference_ = nullptr;

TEST_F(PacerTest, EverySampleInTimeGivesTheReferenceBitsAndSendsOnTheDeadlines) {
  ASSERT_EQ(samples_->size(), std::size_t(scenario_->steps + 1));
  PacedRobot robot(*scenario_);
  robot.arrive(*samples_, kPeriod / 2);
  robot.transport.grant(scenario_->steps, kStart);
  const Outcome o = robot.run();
  ASSERT_EQ(o.exit_code, exit_code::kSuccess) << o.failure;
  EXPECT_EQ(robot.agent.late_samples(), std::vector<std::int64_t>{0});
  const std::string rows = testing::file_text(robot.out.path() + "/" + run::robot_csv_name(2));
  ASSERT_GT(rows.size(), 1000u);
  EXPECT_TRUE(rows == reference_rows()) << "the paced rows differ from the reference simulator's";
  // One message per sample, sample k at cycle k's deadline (sample 0 at the start instant's
  // grant, before the loop).
  const auto sent = robot.transport.sent_to(3);
  ASSERT_EQ(sent.size(), std::size_t(scenario_->steps + 1));
  for (std::int64_t k = 1; k <= scenario_->steps; ++k) {
    EXPECT_EQ(sent[std::size_t(k)].first_step, k);
    EXPECT_EQ(sent[std::size_t(k)].count, 1);
    EXPECT_EQ(sent[std::size_t(k)].sent_ns, kStart + k * kPeriod) << "sample " << k;
  }
  EXPECT_EQ(robot.transport.reports().back().status, ProgressStatus::Done);
  EXPECT_EQ(robot.transport.reports().back().late_samples, 0);
}

TEST_F(PacerTest, ALateSampleIsCountedAndChangesTheRowsFromTheCycleThatLackedIt) {
  PacedRobot robot(*scenario_);
  // Sample 100 arrives exactly at cycle 125's deadline instead of half a period after cycle
  // 100's (the delay is 20): it holds up 101..104 too, so cycles 120..124 lack their sample
  // (100..104) and hold sample 99; cycle 125 has everything (what arrives at a deadline is in
  // time for its cycle).
  robot.arrive(*samples_, kPeriod / 2, {{100, 25 * kPeriod - kPeriod / 2}});
  robot.transport.grant(scenario_->steps, kStart);
  const Outcome o = robot.run();
  ASSERT_EQ(o.exit_code, exit_code::kSuccess) << o.failure;
  EXPECT_EQ(robot.agent.late_samples(), std::vector<std::int64_t>{5});
  EXPECT_EQ(robot.transport.reports().back().late_samples, 5);
  const auto got = lines(testing::file_text(robot.out.path() + "/" + run::robot_csv_name(2)));
  const auto want = lines(reference_rows());
  ASSERT_EQ(got.size(), want.size());
  // Line 0 is the header, line 1 + k the row of step k.
  std::size_t first_difference = 0;
  while (first_difference < got.size() && got[first_difference] == want[first_difference])
    ++first_difference;
  EXPECT_EQ(first_difference, 1u + 120u) << "the rows must differ from step 120 on, not before";
  EXPECT_NE(testing::file_text(robot.out.path() + "/robot_2.json").find("\"late_samples\": 5"),
            std::string::npos)
      << testing::file_text(robot.out.path() + "/robot_2.json");
}

// robot_<id>.json says what clock the figures were taken on (docs/hardware.md, "The figures"):
// on a PC 300 s behind the clock's host, the clock host's CLOCK_MONOTONIC by the offset measured
// and its uncertainty, as handed to the agent; a test's clock says it is one.
TEST_F(PacerTest, TheMetricsRecordTheTimeBaseTheLoopRanOn) {
  auto time_base = [&](std::optional<realtime::ReferenceTime> as_host) {
    PacedRobot robot(*scenario_);
    robot.time.as_host = as_host;
    robot.arrive(*samples_, kPeriod / 2);
    robot.transport.grant(scenario_->steps, kStart);
    const Outcome o = robot.run();
    EXPECT_EQ(o.exit_code, exit_code::kSuccess) << o.failure;
    const nlohmann::json metrics =
        nlohmann::json::parse(testing::file_text(robot.out.path() + "/robot_2.json"));
    return metrics.at("realtime").at("time_base");
  };
  const nlohmann::json behind = time_base(realtime::ReferenceTime(-300'000'000'012, 66'000));
  EXPECT_EQ(behind.at("clock"), "CLOCK_MONOTONIC of the clock's host") << behind;
  EXPECT_EQ(behind.at("measured_offset"), true) << behind;
  EXPECT_DOUBLE_EQ(behind.at("offset_s").get<double>(), -300.000000012) << behind;
  EXPECT_DOUBLE_EQ(behind.at("uncertainty_s").get<double>(), 66e-6) << behind;
  const nlohmann::json own = time_base(realtime::ReferenceTime());  // the clock's host
  EXPECT_EQ(own.at("clock"), "CLOCK_MONOTONIC of the clock's host") << own;
  EXPECT_EQ(own.at("measured_offset"), false) << own;
  EXPECT_EQ(own.at("offset_s"), 0.0) << own;
  EXPECT_EQ(own.at("uncertainty_s"), 0.0) << own;
  const nlohmann::json test = time_base(std::nullopt);
  EXPECT_EQ(test.at("clock"), "a test's clock") << test;
  EXPECT_EQ(test.at("measured_offset"), false) << test;
}

// The edge rows run.mcap records (docs/recording.md, "Edges") carry the latency of the sample
// used at each row, arrival stamp minus send stamp: a late sample's own latency where it is
// used, the held sample's while one is missing, sample 0's for the initial history.
TEST_F(PacerTest, EachEdgeRowCarriesTheLatencyOfTheSampleUsed) {
  scenario::Scenario every_step = *scenario_;
  every_step.output.every = 1;
  PacedRobot robot(every_step);
  // Sent at its cycle's deadline (sample 0 three periods before the start), arriving half a
  // period later, seen at the next deadline: one period. Samples 100..102 arrive 25 periods
  // after they were sent, each alone, so cycles 125..127 use them (their due samples 105..107
  // are held up behind them); 103 and those behind it arrive together at 128.
  std::vector<FakeMessage> samples = *samples_;
  for (FakeMessage& m : samples)
    m.sent_ns = m.first_step == 0 ? kStart - 3 * kPeriod : kStart + m.first_step * kPeriod;
  robot.arrive(samples, kPeriod / 2,
               {{100, 25 * kPeriod - kPeriod / 2},
                {101, 25 * kPeriod - kPeriod / 2},
                {102, 25 * kPeriod - kPeriod / 2},
                {103, 25 * kPeriod - kPeriod / 2}});
  robot.transport.grant(scenario_->steps, kStart);
  const Outcome o = robot.run();
  ASSERT_EQ(o.exit_code, exit_code::kSuccess) << o.failure;
  const auto rows =
      lines(testing::file_text(robot.out.path() + "/" + run::robot_edge_rows_name(2)));
  ASSERT_EQ(rows.size(), std::size_t(1 + scenario_->steps + 1));
  EXPECT_EQ(rows[0], "step,from,to,used,delay,lost,latency_ns");
  // What each sample's latency is: seen at the first deadline at or after its arrival (the
  // virtual clock moves from deadline to deadline; sample 0 arrives while it polls), minus its
  // send stamp. Those held up behind 103 arrive with it.
  std::map<std::int64_t, std::int64_t> expected;
  for (const auto& [at, m] : robot.script) {
    const std::int64_t seen =
        at < kStart ? at : kStart + (at - kStart + kPeriod - 1) / kPeriod * kPeriod;
    expected[m.first_step] = seen - m.sent_ns;
  }
  EXPECT_EQ(expected.at(0), kPeriod);
  EXPECT_EQ(expected.at(99), kPeriod);
  EXPECT_EQ(expected.at(100), 25 * kPeriod);
  EXPECT_EQ(expected.at(104), 24 * kPeriod);
  int late_used = 0;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    long long step = 0, used = 0, delay = 0, latency = 0;
    int from = 0, to = 0, lost = 0;
    ASSERT_EQ(std::sscanf(rows[r].c_str(), "%lld,%d,%d,%lld,%lld,%d,%lld", &step, &from, &to, &used,
                          &delay, &lost, &latency),
              7)
        << rows[r];
    late_used += used >= 100 && used <= 102;
    EXPECT_EQ(latency, expected.at(std::max<long long>(0, used))) << rows[r];
    if (step >= 125 && step <= 127) {
      EXPECT_EQ(used, step - 25) << rows[r];
      EXPECT_EQ(latency, 25 * kPeriod) << rows[r];
    }
  }
  EXPECT_EQ(late_used, 3);
}

TEST_F(PacerTest, NamesAMissingInitialSample) {
  PacedRobot robot(*scenario_);
  std::vector<FakeMessage> later(samples_->begin() + 1, samples_->end());
  for (auto& m : later) robot.script.emplace_back(kStart + 1, m);  // sample 0 never comes
  robot.transport.grant(scenario_->steps, kStart);
  const Outcome o = robot.run();
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_EQ(o.failure, "robot 2: no initial sample from robot(s) 1 by the start instant");
}

TEST_F(PacerTest, NamesAStoppedClockAsSuchWithinItsCheckPeriod) {
  PacedRobot robot(*scenario_);
  robot.arrive(*samples_, kPeriod / 2);
  robot.time.real_sleep_per_call = 300us;  // the loop's checks run on the wall clock
  std::optional<std::chrono::steady_clock::time_point> gone;
  robot.at_time = [&](std::int64_t now) {
    if (!gone && now >= kStart + 100 * kPeriod) {
      gone = std::chrono::steady_clock::now();
      robot.transport.set_clock_present(false);
    }
  };
  robot.transport.grant(scenario_->steps, kStart);
  const Outcome o = robot.run();
  ASSERT_TRUE(gone);
  EXPECT_LT(std::chrono::steady_clock::now() - *gone, 250ms);
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  std::smatch m;
  ASSERT_TRUE(std::regex_match(
      o.failure, m,
      std::regex("robot 2: the clock is gone at step ([0-9]+) \\(it left without stopping the "
                 "run\\)")))
      << o.failure;
  const std::int64_t step = std::stoll(m[1]);
  EXPECT_GE(step, 100);
  EXPECT_LT(step, scenario_->steps);
}

TEST_F(PacerTest, RefusesALockstepClock) {
  PacedRobot robot(*scenario_);
  robot.arrive(*samples_, kPeriod / 2);
  robot.transport.grant(scenario_->steps);  // no start instant
  const Outcome o = robot.run();
  EXPECT_EQ(o.exit_code, exit_code::kFailure);
  EXPECT_EQ(o.failure,
            "robot 2: runs in real time, the clock in lockstep (start both with or both without "
            "--realtime)");
}

TEST_F(PacerTest, EndsTheRunNamingForgedAndDuplicatedSamples) {
  for (const bool duplicate : {false, true}) {
    PacedRobot robot(*scenario_);
    std::vector<FakeMessage> samples(samples_->begin(), samples_->begin() + 50);
    FakeMessage bad = (*samples_)[duplicate ? 30 : 50];
    if (!duplicate) bad.robot = 6;  // robot 6 is no in-neighbour of robot 2
    samples.push_back(bad);
    robot.arrive(samples, kPeriod / 2);
    robot.transport.grant(scenario_->steps, kStart);
    const Outcome o = robot.run();
    EXPECT_EQ(o.exit_code, exit_code::kFailure);
    EXPECT_EQ(o.failure, duplicate ? "robot 2: malformed sample message from robot 1 at step 30: "
                                     "the stream is at step 50 (a repeated or forged sample)"
                                   : "robot 2: malformed sample message from robot 6 at step 50 "
                                     "on the stream of robot 1");
  }
}

// On a PC whose CLOCK_MONOTONIC is 1000 s ahead of the clock host's, the loop's clock reads
// the reference (the host's clock - 1000 s), sleeps to a reference deadline on the host's
// clock (+ 1000 s: not 1000 s early, which would return at once), and a stamp of the host's
// own clock (a link robot's) is brought to the reference the same way.
TEST(Pacer, TheHostTimebaseRunsOnTheReferenceClock) {
  constexpr std::int64_t kAhead = 1000'000'000'000;
  HostTimebase time(realtime::ReferenceTime(kAhead, 100'000));
  const std::int64_t local = realtime::monotonic_ns();
  const std::int64_t now = time.now_ns();
  EXPECT_GE(now, local - kAhead);
  EXPECT_LT(now, local - kAhead + 1'000'000'000);
  const std::int64_t deadline = now + 20'000'000;  // 20 ms on the reference clock
  time.sleep_until_ns(deadline);
  EXPECT_GE(realtime::monotonic_ns(), deadline + kAhead);
  EXPECT_GE(time.now_ns(), deadline);
  EXPECT_LT(time.now_ns() - deadline, 1'000'000'000);
  EXPECT_EQ(time.from_host_clock(local), local - kAhead);
  EXPECT_EQ(HostTimebase().from_host_clock(local), local);  // the clock's host itself
}

TEST(Pacer, RefusesContinuousControl) {
  TempDir out;
  const scenario::Scenario scenario = testing::case2(0.3);
  method::Agent agent = testing::make_test_agent(scenario, 2);
  FakeTransport transport(scenario, 2);
  FakeTimebase time(0);
  EXPECT_THROW(Pacer(scenario, 2, agent, nullptr, transport, testing::test_settings(out.path(), 10),
                     time, realtime::HostGrant{}),
               std::logic_error);
}

}  // namespace
}  // namespace consensus::process
