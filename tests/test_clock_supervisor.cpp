// Supervisor (the clock master's supervision) over a fake transport, without processes or
// DDS: it admits the robots, grants windows beyond the slowest one (one grant from a start
// instant in real time), stops at the horizon, and names who never joined, a silent robot, a
// failed one, a stall, malformed reports, robots of another scenario and a second clock.
#include <gtest/gtest.h>

#include <atomic>
#include <condition_variable>
#include <fstream>
#include <sstream>
#include <thread>

#include "consensus/clock/supervisor.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/run/process.hpp"

namespace consensus::clock {
namespace {

using namespace std::chrono_literals;

class FakeClockTransport : public ClockTransport {
 public:
  // ---- What the test does
  void hello(int robot, bool ready, const std::string& hash) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      hellos_.push_back(Hello{robot, ready, hash});
    }
    changed_.notify_all();
  }
  void progress(const Progress& p) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      progress_.push_back(p);
    }
    changed_.notify_all();
  }
  void report(int robot, std::int64_t step, RobotStatus status = RobotStatus::Running) {
    Progress p;
    p.robot = robot;
    p.completed_step = step;
    p.status = status;
    progress(p);
  }
  void second_clock(const std::string& refusal) {
    std::lock_guard<std::mutex> lock(mutex_);
    other_clock_ = refusal;
  }
  std::vector<std::pair<std::int64_t, std::int64_t>> grants() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return grants_;
  }
  std::vector<std::pair<StopReason, std::string>> stops() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return stops_;
  }

  // ---- ClockTransport
  void take_hellos(const std::function<void(const Hello&)>& each) override {
    std::vector<Hello> arrived;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      arrived.swap(hellos_);
    }
    for (const auto& h : arrived) each(h);
  }
  void take_progress(const std::function<void(const Progress&)>& each) override {
    std::vector<Progress> arrived;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      arrived.swap(progress_);
    }
    for (const auto& p : arrived) each(p);
  }
  void check_other_clocks() override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!other_clock_.empty()) throw Refused(other_clock_);
  }
  void listen(ClockEvents* events) override {
    std::lock_guard<std::mutex> lock(mutex_);
    events_ = events;
  }
  void grant(std::int64_t until_step, std::int64_t start_ns) override {
    std::lock_guard<std::mutex> lock(mutex_);
    grants_.emplace_back(until_step, start_ns);
  }
  void stop(StopReason reason, const std::string& text, std::chrono::milliseconds) override {
    std::lock_guard<std::mutex> lock(mutex_);
    stops_.emplace_back(reason, text);
  }
  void wait(std::chrono::milliseconds limit) override {
    pump();
    {
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait_for(lock, limit, [&] {
        return woken_ || !hellos_.empty() || (events_ && !progress_.empty());
      });
      woken_ = false;
    }
    pump();
  }
  void wake() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      woken_ = true;
    }
    changed_.notify_all();
  }

 private:
  // What a receive thread does: progress that arrived goes to the listening supervisor.
  void pump() {
    ClockEvents* events;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      events = progress_.empty() ? nullptr : events_;
    }
    if (events) events->on_progress();
  }

  mutable std::mutex mutex_;
  std::condition_variable changed_;
  ClockEvents* events_ = nullptr;
  std::vector<Hello> hellos_;
  std::vector<Progress> progress_;
  std::vector<std::pair<std::int64_t, std::int64_t>> grants_;
  std::vector<std::pair<StopReason, std::string>> stops_;
  std::string other_clock_;
  bool woken_ = false;
};

// Paper case 2 (six robots) shortened to 0.3 s: 300 steps.
scenario::Scenario case2() {
  std::ifstream in(std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/paper-case2-T0.02.yaml");
  std::stringstream text;
  text << in.rdbuf();
  std::string yaml = text.str();
  yaml.replace(yaml.find("horizon: 20.0"), 13, "horizon: 0.3");
  yaml.replace(yaml.find("checkpoints: [1, 2, 5, 10, 20]"), 30, "checkpoints: []");
  return scenario::load_scenario_string(yaml, "case2");
}

// A supervisor of case 2 in its own thread, the robots played by the test.
struct SupervisedRun {
  explicit SupervisedRun(std::int64_t window = 20, bool realtime = false)
      : scenario(case2()), hash(scenario::scenario_hash(scenario)) {
    settings.window = window;
    settings.timeouts.discovery = 200ms;
    settings.timeouts.stall = 300ms;
    settings.silence_limit = 200ms;
    settings.quiet = true;
    settings.realtime = realtime;
    settings.start_lead = 0.25;
    settings.report_reason = [this](const std::string& reason) {
      reported = reason;
      stops_when_reported = transport.stops().size();
    };
  }
  void start() {
    supervisor = std::make_unique<Supervisor>(scenario, transport, settings, out);
    thread = std::thread([this] { end = supervisor->run(); });
  }
  void all_ready() {
    for (const auto& robot : scenario.robots) transport.hello(robot.id, true, hash);
  }
  /// Waits until the supervisor granted at least `until` (at most a second).
  void await_grant(std::int64_t until) {
    for (int i = 0; i < 1000 && supervisor->granted() < until; ++i)
      std::this_thread::sleep_for(1ms);
  }
  RunEnd finish() {
    thread.join();
    return end;
  }
  ~SupervisedRun() {
    if (thread.joinable()) thread.join();
  }

  scenario::Scenario scenario;
  std::string hash;
  SupervisorSettings settings;
  FakeClockTransport transport;
  std::ostringstream out;
  std::unique_ptr<Supervisor> supervisor;
  std::thread thread;
  RunEnd end;
  std::string reported;
  std::size_t stops_when_reported = 99;
};

TEST(Supervisor, GrantsWindowsBeyondTheSlowestRobotAndStopsAtTheHorizon) {
  SupervisedRun run(20);
  run.start();
  run.all_ready();
  run.await_grant(20);
  for (int id = 1; id <= 5; ++id) run.transport.report(id, 20);
  run.transport.report(6, 5);
  run.await_grant(25);
  run.transport.report(6, 20);
  run.await_grant(40);
  std::vector<std::int64_t> grants;
  for (const auto& [until, start] : run.transport.grants()) {
    grants.push_back(until);
    EXPECT_EQ(start, 0);  // lockstep: no start instant
  }
  EXPECT_EQ(grants, (std::vector<std::int64_t>{20, 25, 40}));
  for (int id = 1; id <= 6; ++id) run.transport.report(id, 300, RobotStatus::Done);
  const RunEnd end = run.finish();
  EXPECT_EQ(end.reason, StopReason::Horizon);
  EXPECT_EQ(end.text, "horizon t = 0.3 s reached by all 6 robots");
  EXPECT_EQ(run.transport.grants().back().first, 300);  // never beyond the horizon
  ASSERT_EQ(run.transport.stops().size(), 1u);
  EXPECT_EQ(run.transport.stops()[0].first, StopReason::Horizon);
  EXPECT_EQ(run.reported, "");  // a complete run has no reason to report
}

TEST(Supervisor, NamesWhoNeverJoinedAndWhoStillWaits) {
  SupervisedRun run;
  run.start();
  for (int id : {1, 4, 5, 6}) run.transport.hello(id, true, run.hash);
  run.transport.hello(2, false, run.hash);
  const RunEnd end = run.finish();
  EXPECT_EQ(end.reason, StopReason::Failure);
  EXPECT_EQ(end.text,
            "not all robots ready after 0.2 s: robot(s) 3 never joined; robot(s) 2 joined but "
            "still wait for their neighbours' sample streams");
  EXPECT_TRUE(run.transport.grants().empty());
  EXPECT_EQ(run.reported, end.text);
  EXPECT_EQ(run.stops_when_reported, 0u);  // the launcher hears the reason before the stop
  EXPECT_EQ(run.transport.stops().size(), 1u);
}

TEST(Supervisor, RefusesRobotsOfAnotherScenario) {
  {
    SupervisedRun run;
    run.start();
    run.transport.hello(9, true, run.hash);
    EXPECT_EQ(run.finish().text, "robot 9 joined but is not in scenario 'paper-case2-T0.02'");
  }
  SupervisedRun run;
  run.start();
  run.transport.hello(2, false, "0123");
  EXPECT_EQ(run.finish().text,
            "robot 2 runs another scenario (hash 0123, the clock has " + run.hash + "): refused");
}

TEST(Supervisor, NamesASilentRobot) {
  SupervisedRun run;
  run.start();
  run.all_ready();
  run.await_grant(20);
  run.transport.report(4, 10);
  // The others keep reporting; robot 4 says nothing more.
  std::atomic<bool> done{false};
  std::thread others([&] {
    while (!done) {
      for (int id : {1, 2, 3, 5, 6}) run.transport.report(id, 15);
      std::this_thread::sleep_for(20ms);
    }
  });
  const RunEnd end = run.finish();
  done = true;
  others.join();
  EXPECT_EQ(end.reason, StopReason::Failure);
  EXPECT_EQ(end.text, "robot 4 went silent at step 10 (no report for 0.2 s: crashed or hung)");
}

TEST(Supervisor, StopsTheRunWhenARobotFailsQuotingIt) {
  SupervisedRun run;
  run.start();
  run.all_ready();
  run.await_grant(20);
  Progress failed;
  failed.robot = 3;
  failed.completed_step = 12;
  failed.status = RobotStatus::Failed;
  failed.message = "\"robot 3: the state became non-finite\"";
  run.transport.progress(failed);
  const RunEnd end = run.finish();
  EXPECT_EQ(end.reason, StopReason::Failure);
  EXPECT_EQ(end.text, "robot 3 failed: \"robot 3: the state became non-finite\"");
  ASSERT_EQ(run.transport.stops().size(), 1u);
  EXPECT_EQ(run.transport.stops()[0], std::make_pair(StopReason::Failure, end.text));
}

TEST(Supervisor, NamesAStall) {
  SupervisedRun run;
  run.start();
  run.all_ready();
  run.await_grant(20);
  std::atomic<bool> done{false};
  std::thread robots([&] {  // alive, but never beyond step 10
    while (!done) {
      for (int id = 1; id <= 6; ++id) run.transport.report(id, 10);
      std::this_thread::sleep_for(20ms);
    }
  });
  const RunEnd end = run.finish();
  done = true;
  robots.join();
  EXPECT_EQ(end.text, "no robot advanced beyond step 10 for 0.3 s");
}

TEST(Supervisor, EndsTheRunAfterAFewMalformedReports) {
  {
    SupervisedRun run;
    run.start();
    run.all_ready();
    run.await_grant(20);
    for (int i = 0; i < 3; ++i) {
      Progress bad;
      bad.robot = 2;
      bad.malformed = "malformed progress report from robot 2: status 7";
      run.transport.progress(bad);
    }
    EXPECT_EQ(run.finish().text,
              "3 malformed progress reports from robot 2, the last: malformed progress report "
              "from robot 2: status 7");
  }
  SupervisedRun run;
  run.start();
  run.all_ready();
  run.await_grant(20);
  for (int i = 0; i < 3; ++i) run.transport.report(9, 1);
  EXPECT_EQ(run.finish().text,
            "3 progress reports for robot 9, which is not in scenario 'paper-case2-T0.02'");
}

TEST(Supervisor, ASecondClockEndsTheRun) {
  SupervisedRun run;
  run.start();
  run.all_ready();
  run.await_grant(20);
  run.transport.second_clock("another process is publishing as the clock");
  const RunEnd end = run.finish();
  EXPECT_EQ(end.reason, StopReason::Failure);
  EXPECT_EQ(end.text, "another process is publishing as the clock");
}

TEST(Supervisor, AnInterruptStopsTheRunAsInterrupted) {
  SupervisedRun run;
  run.start();
  run.all_ready();
  run.await_grant(20);
  run::stop_requested = true;
  const RunEnd end = run.finish();
  run::stop_requested = false;
  EXPECT_EQ(end.reason, StopReason::Interrupted);
  EXPECT_EQ(end.text, "interrupted");
}

TEST(Supervisor, RealTimeGrantsTheWholeRunFromOneStartInstant) {
  SupervisedRun run(20, true);
  run.start();
  const std::int64_t before = realtime::monotonic_ns();
  run.all_ready();
  run.await_grant(300);
  const std::int64_t after = realtime::monotonic_ns();
  ASSERT_EQ(run.transport.grants().size(), 1u);
  const auto [until, start] = run.transport.grants()[0];
  EXPECT_EQ(until, 300);
  EXPECT_GE(start, before + 250'000'000);  // the start lead, 0.25 s
  EXPECT_LE(start, after + 250'000'000);
  for (int id = 1; id <= 6; ++id) run.transport.report(id, 300, RobotStatus::Done);
  EXPECT_EQ(run.finish().reason, StopReason::Horizon);
  EXPECT_EQ(run.transport.grants().size(), 1u);  // progress never extends it
}

}  // namespace
}  // namespace consensus::clock
