#pragma once
// A Transport without a network, for the tests of the agent's stepping and pacing: what the
// agent sends is recorded (and, joined to a FakeNetwork, delivered to its receivers), what it
// receives is injected by the test, the clock is the test's. Delivery happens in pump(), called
// by the agent's own waits (or by the test), so an agent never re-enters itself.
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "consensus/process/agent_run.hpp"
#include "consensus/process/pacer.hpp"
#include "consensus/process/transport.hpp"

namespace consensus::process::testing {

/// A sample message as the fake carries it: its own copy of the values.
struct FakeMessage {
  int robot = 0;
  std::int64_t first_step = 0;
  std::int32_t count = 0;
  std::vector<double> q, vhat, qdot_r;
  std::int64_t sent_ns = 0;

  static FakeMessage copy(const SampleBatch& b, std::size_t dof) {
    const std::size_t n = std::size_t(b.count) * dof;
    return FakeMessage{b.robot,
                       b.first_step,
                       b.count,
                       std::vector<double>(b.q, b.q + n),
                       std::vector<double>(b.vhat, b.vhat + n),
                       std::vector<double>(b.qdot_r, b.qdot_r + n),
                       b.sent_ns};
  }
  /// `count` samples of robot `robot` from `first` on, every value `value`.
  static FakeMessage constant(int robot, std::int64_t first, std::int32_t count, std::size_t dof,
                              double value = 0.1) {
    const std::size_t n = std::size_t(count) * dof;
    return FakeMessage{robot,
                       first,
                       count,
                       std::vector<double>(n, value),
                       std::vector<double>(n, 0.0),
                       std::vector<double>(n, 0.0),
                       0};
  }
  SampleBatch view() const {
    SampleBatch b;
    b.robot = robot;
    b.first_step = first_step;
    b.count = count;
    b.q = q.data();
    b.vhat = vhat.data();
    b.qdot_r = qdot_r.data();
    b.sent_ns = sent_ns;
    return b;
  }
};

/// A progress report as recorded (its positions copied).
struct FakeReport {
  std::int64_t completed_step = 0;
  ProgressStatus status = ProgressStatus::Running;
  std::string message;
  std::int64_t late_samples = 0;
};

class FakeTransport : public Transport {
 public:
  FakeTransport(const scenario::Scenario& scenario, int robot)
      : robot_(robot),
        edges_(robot_edges(scenario, robot)),
        dof_(std::size_t(scenario::resolve_robot(scenario, robot).dof())),
        inbox_(edges_.senders.size()),
        sent_(edges_.receivers.size()),
        full_(edges_.receivers.size(), false) {}

  // ---- What the test does
  /// Samples arriving on the in-edge from robot `sender` (delivered at the next pump).
  void inject(int sender, FakeMessage message) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      inbox_[in_edge(sender)].push_back(std::move(message));
    }
    changed_.notify_all();
  }
  void grant(std::int64_t until_step, std::int64_t start_ns = 0) {
    Grant g;
    g.until_step = until_step;
    g.start_ns = start_ns;
    push_grant(g);
  }
  void malformed_grant(const std::string& why) {
    Grant g;
    g.malformed = why;
    push_grant(g);
  }
  void stop(bool horizon, const std::string& reason) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      StopOrder s;
      s.horizon = horizon;
      s.reason = reason;
      stops_.push_back(s);
      stop_arrived_ = true;
    }
    changed_.notify_all();
  }
  /// The clock is there (true) or has left (false).
  void set_clock_present(bool present) {
    std::lock_guard<std::mutex> lock(mutex_);
    clock_present_ = present;
  }
  void set_unmatched(const std::string& gap) {
    std::lock_guard<std::mutex> lock(mutex_);
    unmatched_ = gap;
  }
  /// While set, sends on the out-edge to `receiver` find its history full.
  void set_history_full(int receiver, bool full) {
    std::lock_guard<std::mutex> lock(mutex_);
    full_[out_edge(receiver)] = full;
  }
  /// While set, take_samples calls `thrower` instead of handing anything on: a transport
  /// that fails (an intruder, a malformed message, a failed read) throws from there.
  void fail_takes(std::function<void()> thrower) {
    std::lock_guard<std::mutex> lock(mutex_);
    take_failure_ = std::move(thrower);
  }
  /// Sends the clock's horizon stop when this robot reports Done (what the clock does once
  /// every robot reached the horizon).
  void stop_when_done(bool on) { stop_when_done_ = on; }
  /// Called with every message sent on an out-edge (receiver, message), outside any lock.
  std::function<void(int, const FakeMessage&)> on_send;
  /// Called with every report, outside any lock.
  std::function<void(const FakeReport&)> on_report;

  std::vector<FakeMessage> sent_to(int receiver) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return sent_[out_edge(receiver)];
  }
  std::vector<FakeReport> reports() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return reports_;
  }
  std::vector<bool> hellos() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return hellos_;
  }
  bool listening() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return events_ != nullptr;
  }

  /// Hands what arrived to the listening agent (its events), as a receive thread would.
  void pump() {
    TransportEvents* events;
    std::vector<std::size_t> edges;
    bool grants;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      events = events_;
      if (!events) return;
      for (std::size_t j = 0; j < inbox_.size(); ++j)
        if (!inbox_[j].empty()) edges.push_back(j);
      grants = listen_grants_ && !grants_.empty();
    }
    for (std::size_t j : edges) events->on_samples(j);
    if (grants) events->on_grants();
  }

  // ---- Transport
  std::string unmatched() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return unmatched_;
  }
  void hello(bool ready) override {
    std::lock_guard<std::mutex> lock(mutex_);
    hellos_.push_back(ready);
  }
  void listen(TransportEvents* events, bool grants) override {
    std::lock_guard<std::mutex> lock(mutex_);
    events_ = events;
    listen_grants_ = grants;
  }
  bool send(std::size_t out_edge, const SampleBatch& batch) override {
    FakeMessage m = FakeMessage::copy(batch, dof_);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (full_.at(out_edge)) return false;
      sent_[out_edge].push_back(m);
    }
    if (on_send) on_send(edges_.receivers[out_edge], m);
    return true;
  }
  void wait_for_acks(std::size_t, std::chrono::milliseconds limit) override {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait_for(lock, limit);
  }
  void take_samples(std::size_t in_edge,
                    const std::function<void(const SampleBatch&)>& each) override {
    std::vector<FakeMessage> arrived;
    std::function<void()> failure;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      arrived.swap(inbox_.at(in_edge));
      failure = take_failure_;
    }
    if (failure && !arrived.empty()) failure();
    for (const auto& m : arrived) each(m.view());
  }
  void drop_samples(std::size_t in_edge) override {
    std::lock_guard<std::mutex> lock(mutex_);
    inbox_.at(in_edge).clear();
  }
  void take_grants(const std::function<void(const Grant&)>& each) override {
    std::vector<Grant> arrived;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      arrived.swap(grants_);
    }
    for (const auto& g : arrived) each(g);
  }
  void take_stops(const std::function<void(const StopOrder&)>& each) override {
    std::vector<StopOrder> arrived;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      arrived.swap(stops_);
    }
    for (const auto& s : arrived) each(s);
  }
  bool clock_present() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return clock_present_;
  }
  void report(const ProgressReport& r) override {
    const FakeReport copy{r.completed_step, r.status, r.message, r.late_samples};
    {
      std::lock_guard<std::mutex> lock(mutex_);
      reports_.push_back(copy);
    }
    if (on_report) on_report(copy);
    if (stop_when_done_ && r.status == ProgressStatus::Done) stop(true, "\"horizon\"");
  }
  void wait_for_report_delivery(std::chrono::milliseconds) override {}
  void wait(std::chrono::milliseconds limit) override {
    pump();
    {
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait_for(lock, limit, [&] { return woken_ || stop_arrived_ || pending(); });
      woken_ = false;
      stop_arrived_ = false;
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

  std::size_t in_edge(int sender) const {
    return std::size_t(std::find(edges_.senders.begin(), edges_.senders.end(), sender) -
                       edges_.senders.begin());
  }
  std::size_t out_edge(int receiver) const {
    return std::size_t(std::find(edges_.receivers.begin(), edges_.receivers.end(), receiver) -
                       edges_.receivers.begin());
  }

 private:
  void push_grant(const Grant& g) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      grants_.push_back(g);
    }
    changed_.notify_all();
  }
  // Callers hold mutex_.
  bool pending() const {
    if (events_ && listen_grants_ && !grants_.empty()) return true;
    for (const auto& in : inbox_)
      if (events_ && !in.empty()) return true;
    return false;
  }

  int robot_;
  RobotEdges edges_;
  std::size_t dof_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  TransportEvents* events_ = nullptr;
  bool listen_grants_ = false;
  std::vector<std::vector<FakeMessage>> inbox_;
  std::vector<std::vector<FakeMessage>> sent_;
  std::vector<bool> full_;
  std::vector<Grant> grants_;
  std::vector<StopOrder> stops_;
  std::vector<FakeReport> reports_;
  std::vector<bool> hellos_;
  std::string unmatched_;
  std::function<void()> take_failure_;
  bool clock_present_ = true;
  bool woken_ = false, stop_arrived_ = false;
  bool stop_when_done_ = false;
};

/// The fake transports of a whole run, joined: what one robot sends arrives at its receiver,
/// and a clock grants `window` steps beyond the slowest robot's progress and stops every robot
/// once all are done, as consensus-clock does.
class FakeNetwork {
 public:
  FakeNetwork(const scenario::Scenario& scenario, std::int64_t window)
      : steps_(scenario.steps), window_(window) {
    for (const auto& robot : scenario.robots) {
      auto t = std::make_unique<FakeTransport>(scenario, robot.id);
      const int id = robot.id;
      t->on_send = [this, id](int receiver, const FakeMessage& m) {
        transports_.at(receiver)->inject(id, m);
        std::lock_guard<std::mutex> lock(mutex_);
        transcript_[{id, receiver}].push_back(m);
      };
      t->on_report = [this, id](const FakeReport& r) { reported(id, r); };
      completed_[id] = -1;
      transports_[id] = std::move(t);
    }
  }
  FakeTransport& transport(int robot) { return *transports_.at(robot); }
  /// The clock's first grant (all robots ready).
  void start() {
    for (auto& [id, t] : transports_) t->grant(std::min(steps_, window_));
  }
  /// Every message sent on the edge `from` -> `to`, in order.
  std::vector<FakeMessage> transcript(int from, int to) const {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = transcript_.find({from, to});
    return it == transcript_.end() ? std::vector<FakeMessage>{} : it->second;
  }
  /// The largest grant given.
  std::int64_t granted() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return granted_;
  }

 private:
  void reported(int id, const FakeReport& r) {
    std::optional<std::int64_t> grant;
    bool all_done = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      completed_[id] = std::max(completed_[id], r.completed_step);
      if (r.status == ProgressStatus::Done) done_[id] = true;
      std::int64_t slowest = steps_;
      for (const auto& [robot, step] : completed_) slowest = std::min(slowest, step);
      const std::int64_t until = std::min(steps_, slowest + window_);
      if (until > granted_) grant = granted_ = until;
      all_done = done_.size() == transports_.size();
    }
    if (grant)
      for (auto& [robot, t] : transports_) t->grant(*grant);
    if (all_done)
      for (auto& [robot, t] : transports_) t->stop(true, "\"horizon\"");
  }

  std::int64_t steps_, window_;
  std::map<int, std::unique_ptr<FakeTransport>> transports_;
  mutable std::mutex mutex_;
  std::map<int, std::int64_t> completed_;
  std::map<int, bool> done_;
  std::int64_t granted_ = 0;
  std::map<std::pair<int, int>, std::vector<FakeMessage>> transcript_;
};

/// Virtual CLOCK_MONOTONIC for the pacer: sleeping moves it forward at once, then calls
/// `at_time(now)` (the test delivers what has arrived by then).
class FakeTimebase : public Timebase {
 public:
  explicit FakeTimebase(std::int64_t now_ns) : now_(now_ns) {}
  std::int64_t now_ns() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return now_;
  }
  void sleep_until_ns(std::int64_t deadline_ns) override {
    std::int64_t now;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      now_ = std::max(now_, deadline_ns);
      now = now_;
    }
    if (real_sleep_per_call.count() > 0) std::this_thread::sleep_for(real_sleep_per_call);
    if (at_time) at_time(now);
  }
  std::optional<realtime::ReferenceTime> reference() const override { return as_host; }
  std::function<void(std::int64_t)> at_time;
  /// Wall time each sleep also takes (for the loop's wall-clock checks).
  std::chrono::microseconds real_sleep_per_call{0};
  /// The conversion this clock stands for (none: it says it is a test's clock).
  std::optional<realtime::ReferenceTime> as_host;

 private:
  std::mutex mutex_;
  std::int64_t now_;
};

}  // namespace consensus::process::testing

// ---- Scenarios and run folders of these tests
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "consensus/method/robot_backends.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::process::testing {

/// Paper case 2 (six robots, strongly connected, delays of 20 steps) shortened to `horizon`
/// seconds; `sampled`: sampled-data control of simulated arms (what real time runs).
inline scenario::Scenario case2(double horizon, bool sampled = false) {
  std::ifstream in(std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/paper-case2-T0.02.yaml");
  std::stringstream text;
  text << in.rdbuf();
  std::string yaml = text.str();
  auto replace = [&](const std::string& from, const std::string& to) {
    const auto at = yaml.find(from);
    if (at == std::string::npos) throw std::runtime_error("no '" + from + "' in case 2");
    yaml.replace(at, from.size(), to);
  };
  std::ostringstream h;
  h << "horizon: " << horizon;
  replace("horizon: 20.0", h.str());
  replace("checkpoints: [1, 2, 5, 10, 20]", "checkpoints: []");
  replace("every: 10", "every: 1");  // every step a row: every bit is compared
  if (sampled)
    replace("gravity: 0.0",
            "gravity: 0.0\ncontrol: {mode: sampled}\nhardware: {backend: analytic}");
  return scenario::load_scenario_string(yaml, "case2");
}

/// The Agent a consensus-agent process builds for `robot` (no link robot).
inline method::Agent make_test_agent(const scenario::Scenario& scenario, int robot) {
  const method::RobotSetup setup = scenario::resolve_robot(scenario, robot);
  if (setup.control.mode == method::ControlMode::Continuous) return method::Agent(setup);
  return method::Agent(setup, method::make_simulated_robot(setup));
}

/// A fresh folder under the system's temporary one, removed with its contents at the end.
class TempDir {
 public:
  TempDir() {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "consensus-process-test-XXXXXX").string();
    if (!mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  std::string path() const { return path_.string(); }
  std::string sub(const std::string& name) const {
    std::filesystem::create_directories(path_ / name);
    return (path_ / name).string();
  }

 private:
  std::filesystem::path path_;
};

inline std::string file_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "(no file " + path + ")";
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// Short timeouts: a test that waits ends in well under a second.
inline RunSettings test_settings(const std::string& out_dir, std::int64_t window) {
  RunSettings s;
  s.out_dir = out_dir;
  s.window = window;
  s.timeouts.discovery = std::chrono::milliseconds(300);
  s.timeouts.stall = std::chrono::milliseconds(300);
  s.timeouts.heartbeat = std::chrono::milliseconds(40);
  return s;
}

}  // namespace consensus::process::testing
