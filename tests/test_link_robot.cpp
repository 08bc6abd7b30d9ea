// The link backend end to end: LinkRobot (agent side) against a real consensus-robot process on
// 127.0.0.1. Every wait is bounded and every spawned robot is killed in teardown.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "consensus/plant/hardware_settings.hpp"
#include "consensus/plant/link_key.hpp"
#include "consensus/plant/link_protocol.hpp"
#include "consensus/plant/link_robot.hpp"
#include "consensus/plant/sampled_arm.hpp"
#include "consensus/plant/udp_link.hpp"
#include "consensus/scenario/scenario.hpp"

using consensus::method::RobotSetup;
using consensus::scenario::load_scenario_file;
using consensus::scenario::resolve_robot;

namespace {

using namespace consensus;
using namespace consensus::plant;
using Clock = std::chrono::steady_clock;

const std::string kRobotBinary = CONSENSUS_BINARY_DIR "/bin/consensus-robot";
const std::string kScenario = CONSENSUS_SOURCE_DIR "/launch/scenarios/paper-case1.yaml";

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The key of the tests' links (a driver started by hand reads it from a 0600 file).
const LinkKey& test_key() {
  static const LinkKey key = generate_link_key();
  return key;
}

/// One consensus-robot child process with its own temporary folder and key file.
class RobotProcess {
 public:
  explicit RobotProcess(std::vector<std::string> extra) {
    char pattern[] = "/tmp/test_link_robot.XXXXXX";
    const char* made = mkdtemp(pattern);
    if (!made) throw std::runtime_error("mkdtemp failed");
    dir_ = made;
    port_file_ = dir_ + "/port";
    counters_file_ = dir_ + "/counters.json";
    key_file_ = dir_ + "/robot.key";
    const int fd = ::open(key_file_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd < 0) throw std::runtime_error("cannot make the key file");
    const std::string text = link_key_text(test_key());
    const bool written = ::write(fd, text.data(), text.size()) == ssize_t(text.size());
    ::close(fd);
    if (!written) throw std::runtime_error("cannot write the key file");
    std::vector<std::string> args = {kRobotBinary, kScenario,     "--id",        "1",
                                     "--key-file", key_file_,     "--port-file", port_file_,
                                     "--counters", counters_file_};
    args.insert(args.end(), extra.begin(), extra.end());
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = fork();
    if (pid_ == 0) {
      execv(argv[0], argv.data());
      _exit(127);
    }
    if (pid_ < 0) throw std::runtime_error("fork failed");
  }
  ~RobotProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      if (!wait_exit(2.0)) {
        kill(pid_, SIGKILL);
        waitpid(pid_, &status_, 0);
      }
    }
    std::remove(port_file_.c_str());
    std::remove((port_file_ + ".tmp").c_str());
    std::remove(counters_file_.c_str());
    std::remove((counters_file_ + ".tmp").c_str());
    std::remove(key_file_.c_str());
    rmdir(dir_.c_str());
  }

  /// The robot's port from the port file (0 after `seconds` without it).
  std::uint16_t port(double seconds = 10.0) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
    while (Clock::now() < deadline) {
      const std::string text = read_text(port_file_);
      if (!text.empty()) return std::uint16_t(std::stoi(text));
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return 0;
  }
  /// Waits up to `seconds` for the child to exit; true when it did (status in status()).
  bool wait_exit(double seconds) {
    if (pid_ <= 0) return true;
    const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
    do {
      if (waitpid(pid_, &status_, WNOHANG) == pid_) {
        pid_ = -1;
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    } while (Clock::now() < deadline);
    return false;
  }
  void kill_now() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status_, 0);
      pid_ = -1;
    }
  }
  int status() const { return status_; }
  nlohmann::json counters() const { return nlohmann::json::parse(read_text(counters_file_)); }

 private:
  std::string dir_, port_file_, counters_file_, key_file_;
  pid_t pid_ = -1;
  int status_ = 0;
};

RobotSetup robot1() { return resolve_robot(load_scenario_file(kScenario), 1); }

bool bit_equal(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * std::size_t(a.size())) == 0;
}

/// The datagram of `c` MAC'd with `key` (the run's key by default: a holder of the key).
std::vector<std::uint8_t> command_bytes(const LinkCommandPacket& c,
                                        const LinkKey& key = test_key()) {
  LinkMac mac(key);
  std::vector<std::uint8_t> out(kLinkMaxPacketSize);
  out.resize(encode_command(c, mac, out.data(), out.size()));
  return out;
}

}  // namespace

TEST(LinkRobot, LockstepMatchesTheInProcessArmBitForBitDespiteGarbage) {
  const RobotSetup setup = robot1();
  RobotProcess robot({});
  const std::uint16_t port = robot.port();
  ASSERT_NE(port, 0) << "consensus-robot wrote no port file";

  const int n = setup.dof();
  LinkRobot link(1, n, UdpAddress::loopback(port), test_key(), 5.0);
  ASSERT_TRUE(link.configure(setup.step).ok());
  const RobotStatus activated = link.activate();
  ASSERT_TRUE(activated.ok()) << activated.message;

  AnalyticSampledArm reference(setup.model, setup.true_parameters, setup.q0, setup.v0,
                               physics_substeps(setup.step, setup.hardware.physics_step));
  ASSERT_TRUE(reference.configure(setup.step).ok());
  ASSERT_TRUE(reference.activate().ok());

  UdpEndpoint intruder;  // garbage and replays from another socket on 127.0.0.1
  const UdpAddress robot_address = UdpAddress::loopback(port);
  auto send = [&](std::vector<std::uint8_t> bytes) {
    intruder.send_to(robot_address, bytes.data(), bytes.size());
  };

  JointMeasurement got, want;
  Eigen::VectorXd tau(n);
  for (int k = 0; k < 1000; ++k) {
    const RobotStatus r = link.read(got);
    ASSERT_TRUE(r.ok()) << r.message;
    ASSERT_TRUE(reference.read(want).ok());
    ASSERT_EQ(got.sequence, k);
    ASSERT_EQ(got.sequence, want.sequence);
    ASSERT_TRUE(bit_equal(got.q, want.q)) << "step " << k;
    ASSERT_TRUE(bit_equal(got.v, want.v)) << "step " << k;
    ASSERT_EQ(got.stamp, want.stamp);
    for (int i = 0; i < n; ++i)
      tau[i] = -20.0 * (want.q[i] - 0.3) - 2.0 * want.v[i] + std::sin(0.01 * k + i);

    if (k >= 200 && k < 210) {
      LinkCommandPacket c;
      c.robot_id = 1;
      c.session_id = link.session_id();
      c.sequence = std::uint64_t(k) - 1;  // the last applied command: a duplicate
      c.tau = tau;
      c.counter = 1000000 + std::uint64_t(k);
      std::vector<std::uint8_t> good = command_bytes(c);
      send(good);  // duplicated, but from another address than the agent's: wrong sender
      send(std::vector<std::uint8_t>(good.begin(), good.begin() + 20));  // truncated
      std::vector<std::uint8_t> forged = good;
      forged[40] ^= 0x5A;
      send(forged);                                 // altered: bad MAC
      send(command_bytes(c, generate_link_key()));  // another key: bad MAC
      std::vector<std::uint8_t> version = good;
      version[4] = 7;
      send(version);  // wrong version
      c.sequence = std::uint64_t(k) - 5 < std::uint64_t(k) ? std::uint64_t(k) - 5 : 0;
      send(command_bytes(c));  // out of order (old)
      c.sequence = 1000000;
      send(command_bytes(c));  // out of order (far ahead)
      c.sequence = std::uint64_t(k);
      c.session_id = link.session_id() + 1;
      send(command_bytes(c));  // a stale run
    }
    const RobotStatus w = link.write(tau);
    ASSERT_TRUE(w.ok()) << w.message;
    ASSERT_TRUE(reference.write(tau).ok());
  }
  ASSERT_TRUE(link.read(got).ok());
  ASSERT_TRUE(reference.read(want).ok());
  EXPECT_TRUE(bit_equal(got.q, want.q));
  EXPECT_EQ(got.sequence, 1000);

  ASSERT_TRUE(link.deactivate().ok());
  ASSERT_TRUE(robot.wait_exit(10.0)) << "consensus-robot did not exit on the stop command";
  ASSERT_TRUE(WIFEXITED(robot.status()));
  EXPECT_EQ(WEXITSTATUS(robot.status()), 0);

  const nlohmann::json c = robot.counters();
  EXPECT_EQ(c["accepted"].get<int>(), 1000);
  EXPECT_EQ(c["steps"].get<int>(), 1000);
  EXPECT_EQ(c["rejected_by_reason"]["truncated"].get<int>(), 10);
  EXPECT_EQ(c["rejected_by_reason"]["bad_mac"].get<int>(), 20);
  EXPECT_EQ(c["rejected_by_reason"]["wrong_version"].get<int>(), 10);
  EXPECT_EQ(c["rejected_by_reason"]["wrong_session"].get<int>(), 10);
  // Authentic commands (a key holder's) from another address than the pinned agent's.
  EXPECT_EQ(c["rejected_by_reason"]["wrong_sender"].get<int>(), 30);
  EXPECT_EQ(c["ahead"].get<int>(), 0);
  EXPECT_EQ(c["agent"].get<std::string>(), link.local_address().to_string());
  const std::string intruder_at = intruder.local().to_string();
  bool named = false;
  for (const auto& w : c["warnings"])
    named |= w.get<std::string>() ==
             "robot 1 refused 20 packets from " + intruder_at + " without a valid MAC";
  EXPECT_TRUE(named) << c["warnings"].dump();
  EXPECT_EQ(c["clamps"].get<int>(), 0);
  EXPECT_EQ(c["received"].get<int>(), c["accepted"].get<int>() + c["rejected"].get<int>() +
                                          c["queries"].get<int>() + 1);  // + the stop command
  // The agent's side: nothing reached it (nothing of the intruder's was answered), and every
  // cycle was accepted.
  EXPECT_EQ(link.counters().accepted, 1001u);
  EXPECT_EQ(link.counters().rejected, 0u);
}

TEST(LinkRobot, FreeRunRobotStopsItselfWhenTheAgentFallsSilent) {
  const RobotSetup setup = robot1();
  const int watchdog = setup.hardware.watchdog_periods;
  RobotProcess robot({"--free-run"});
  const std::uint16_t port = robot.port();
  ASSERT_NE(port, 0);

  UdpEndpoint agent;
  LinkCommandPacket query;
  query.robot_id = 1;
  query.session_id = 42;
  query.sequence = 0;
  query.flags = command_flags::kQuery;
  query.tau.setZero(setup.dof());
  const std::vector<std::uint8_t> bytes = command_bytes(query);
  ASSERT_TRUE(agent.send_to(UdpAddress::loopback(port), bytes.data(), bytes.size()).ok());
  // A query is answered but does not start the robot's clock; the first torque command does.
  LinkCommandPacket first = query;
  first.flags = 0;
  first.counter = query.counter + 1;  // a datagram of its own, not a replay of the query
  const std::vector<std::uint8_t> step0 = command_bytes(first);
  ASSERT_TRUE(agent.send_to(UdpAddress::loopback(port), step0.data(), step0.size()).ok());

  // Then silence: read states until the watchdog's fault appears.
  const LinkExpectation expect{1, 42, setup.dof()};
  LinkStatePacket state;
  LinkMac mac(test_key());
  std::vector<std::uint8_t> buffer(kLinkMaxPacketSize);
  std::int64_t first_fault = -1, last_clean = -1;
  const auto deadline = Clock::now() + std::chrono::seconds(10);
  while (first_fault < 0 && Clock::now() < deadline) {
    const UdpResult got =
        agent.receive(buffer.data(), buffer.size(), std::chrono::milliseconds(200));
    if (!got.ok()) continue;
    if (decode_state(buffer.data(), got.size, expect, mac, state) != LinkDecodeResult::Ok) continue;
    if (state.flags & state_flags::kFaultWatchdog) {
      first_fault = std::int64_t(state.sequence);
      EXPECT_EQ(state.fault, LinkFaultCode::Watchdog);
    } else {
      last_clean = std::int64_t(state.sequence);
    }
  }
  ASSERT_GE(first_fault, 0) << "no watchdog fault within 10 s";
  EXPECT_LE(first_fault, watchdog + 1);
  EXPECT_GE(first_fault, watchdog - 1);
  EXPECT_LT(last_clean, first_fault);

  ASSERT_TRUE(robot.wait_exit(10.0)) << "the robot did not exit after its watchdog";
  ASSERT_TRUE(WIFEXITED(robot.status()));
  EXPECT_NE(WEXITSTATUS(robot.status()), 0);
  EXPECT_EQ(robot.counters()["fault"].get<std::string>(), "watchdog");
}

TEST(LinkRobot, SilentRobotTimesOutNamingIt) {
  UdpEndpoint silent;  // bound, never answers
  LinkRobot link(3, 2, silent.local(), test_key(), 0.3);
  ASSERT_TRUE(link.configure(1e-3).ok());
  const auto start = Clock::now();
  const RobotStatus r = link.activate();
  const double took = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_EQ(r.code, RobotStatusCode::Timeout);
  // The status says what happened; the agent names the robot (describe(): where it is).
  EXPECT_EQ(r.message, "sent no state for 0.3 s");
  EXPECT_EQ(link.describe(), silent.local().to_string());
  EXPECT_GE(took, 0.29);
  EXPECT_LT(took, 1.5);
  EXPECT_GE(link.retransmissions(), 1u);
  JointMeasurement m;
  EXPECT_EQ(link.read(m).code, RobotStatusCode::Timeout);
}

TEST(LinkRobot, KilledRobotMidRunTimesOutNamingIt) {
  const RobotSetup setup = robot1();
  RobotProcess robot({});
  const std::uint16_t port = robot.port();
  ASSERT_NE(port, 0);
  LinkRobot link(1, setup.dof(), UdpAddress::loopback(port), test_key(), 0.5);
  ASSERT_TRUE(link.configure(setup.step).ok());
  ASSERT_TRUE(link.activate().ok());
  const Eigen::VectorXd tau = Eigen::VectorXd::Constant(setup.dof(), 0.1);
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(link.write(tau).ok());
  robot.kill_now();
  const auto start = Clock::now();
  const RobotStatus r = link.write(tau);
  const double took = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_EQ(r.code, RobotStatusCode::Timeout);
  EXPECT_EQ(r.message, "sent no state for 0.5 s");
  EXPECT_EQ(link.describe(), "127.0.0.1:" + std::to_string(port));
  EXPECT_LT(took, 2.0);
}

TEST(LinkRobot, WrongRobotStatesAreCountedAndIgnored) {
  // A fake robot that answers the query first with garbage and another robot's state, then
  // with the right one.
  UdpEndpoint fake;
  LinkRobot link(2, 2, fake.local(), test_key(), 2.0);
  ASSERT_TRUE(link.configure(1e-3).ok());
  std::thread responder([&] {
    std::vector<std::uint8_t> buffer(kLinkMaxPacketSize);
    UdpAddress from;
    const UdpResult got =
        fake.receive(buffer.data(), buffer.size(), std::chrono::seconds(2), &from);
    if (!got.ok()) return;
    LinkStatePacket s;
    s.robot_id = 2;
    s.session_id = link.session_id();
    s.sequence = 0;
    s.flags = state_flags::kActive;
    s.q = Eigen::Vector2d(0.5, -0.25);
    s.v = Eigen::Vector2d::Zero();
    std::vector<std::uint8_t> out(kLinkMaxPacketSize);
    LinkMac mac(test_key());
    const std::size_t size = encode_state(s, mac, out.data(), out.size());
    const std::uint8_t junk[5] = {1, 2, 3, 4, 5};
    fake.send_to(from, junk, sizeof junk);  // truncated
    LinkStatePacket other = s;
    other.robot_id = 9;
    std::vector<std::uint8_t> o(kLinkMaxPacketSize);
    fake.send_to(from, o.data(), encode_state(other, mac, o.data(), o.size()));  // wrong robot
    fake.send_to(from, out.data(), size);
  });
  const RobotStatus r = link.activate();
  responder.join();
  ASSERT_TRUE(r.ok()) << r.message;
  JointMeasurement m;
  ASSERT_TRUE(link.read(m).ok());
  EXPECT_EQ(m.q[0], 0.5);
  EXPECT_EQ(link.counters().rejected_by_reason[std::size_t(LinkDecodeResult::Truncated)], 1u);
  EXPECT_EQ(link.counters().rejected_by_reason[std::size_t(LinkDecodeResult::WrongRobot)], 1u);
  EXPECT_EQ(link.counters().accepted, 1u);
}

namespace {

/// A hand-made agent on its own socket: sends commands with the key, reads the robot's states.
struct ManualAgent {
  UdpEndpoint socket;
  UdpAddress robot;
  LinkMac mac{test_key()};
  LinkExpectation expect;
  std::uint64_t counter = 0;
  std::vector<std::uint8_t> buffer = std::vector<std::uint8_t>(kLinkMaxPacketSize);

  ManualAgent(std::uint16_t port, int dof)
      : robot(UdpAddress::loopback(port)), expect{1, 77, dof} {}
  std::vector<std::uint8_t> command(std::uint64_t step, const Eigen::VectorXd& tau,
                                    std::uint16_t flags = 0) {
    LinkCommandPacket c;
    c.robot_id = 1;
    c.session_id = 77;
    c.sequence = step;
    c.counter = ++counter;
    c.flags = flags;
    c.tau = tau;
    return command_bytes(c);
  }
  void send(const std::vector<std::uint8_t>& bytes) {
    ASSERT_TRUE(socket.send_to(robot, bytes.data(), bytes.size()).ok());
  }
  /// The next authentic state within `seconds`, or nothing.
  std::optional<LinkStatePacket> state(double seconds) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
    while (Clock::now() < deadline) {
      const UdpResult got = socket.receive(
          buffer.data(), buffer.size(),
          std::chrono::duration_cast<std::chrono::nanoseconds>(deadline - Clock::now()));
      LinkStatePacket s;
      if (got.ok() && decode_state(buffer.data(), got.size, expect, mac, s) == LinkDecodeResult::Ok)
        return s;
    }
    return std::nullopt;
  }
};

}  // namespace

TEST(LinkRobot, ReplayedAndForgedCommandsMoveNothingAndAreNamed) {
  const RobotSetup setup = robot1();
  const int n = setup.dof();
  RobotProcess robot({});
  const std::uint16_t port = robot.port();
  ASSERT_NE(port, 0);
  AnalyticSampledArm reference(setup.model, setup.true_parameters, setup.q0, setup.v0,
                               physics_substeps(setup.step, setup.hardware.physics_step));
  ASSERT_TRUE(reference.configure(setup.step).ok());
  ASSERT_TRUE(reference.activate().ok());

  ManualAgent agent(port, n);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n), tau = Eigen::VectorXd::Constant(n, 2.5);
  agent.send(agent.command(0, zero, command_flags::kQuery));
  ASSERT_TRUE(agent.state(5.0)) << "no state of step 0";
  const std::vector<std::uint8_t> step0 = agent.command(0, tau);
  agent.send(step0);
  std::optional<LinkStatePacket> s1 = agent.state(5.0);
  ASSERT_TRUE(s1);
  EXPECT_EQ(s1->sequence, 1u);
  ASSERT_TRUE(reference.write(tau).ok());

  // The agent's own datagram again, from its own address: a replay, neither applied nor
  // answered (a retransmission would carry a new counter).
  agent.send(step0);
  // Forged: a torque of 40 N m in an otherwise authentic command, the MAC left as it was.
  std::vector<std::uint8_t> forged = agent.command(1, Eigen::VectorXd::Constant(n, 40.0));
  const std::vector<std::uint8_t> honest = agent.command(1, tau);
  std::copy(honest.end() - kLinkMacSize, honest.end(), forged.end() - kLinkMacSize);
  agent.send(forged);
  EXPECT_FALSE(agent.state(0.3)) << "the robot answered a replayed or forged command";

  agent.send(honest);  // step 1, as the agent commanded it
  std::optional<LinkStatePacket> s2 = agent.state(5.0);
  ASSERT_TRUE(s2);
  EXPECT_EQ(s2->sequence, 2u);
  ASSERT_TRUE(reference.write(tau).ok());
  JointMeasurement want;
  ASSERT_TRUE(reference.read(want).ok());
  EXPECT_TRUE(bit_equal(s2->q, want.q)) << "the arm moved otherwise than commanded";

  agent.send(agent.command(2, zero, command_flags::kStop));
  ASSERT_TRUE(robot.wait_exit(10.0));
  const nlohmann::json c = robot.counters();
  EXPECT_EQ(c["accepted"].get<int>(), 2);
  EXPECT_EQ(c["rejected_by_reason"]["replay"].get<int>(), 1);
  EXPECT_EQ(c["rejected_by_reason"]["bad_mac"].get<int>(), 1);
  const std::string at = agent.socket.local().to_string();
  const std::string warnings = c["warnings"].dump();
  EXPECT_NE(warnings.find("robot 1 refused 1 packet from " + at + " without a valid MAC"),
            std::string::npos)
      << warnings;
  EXPECT_NE(warnings.find("robot 1 refused 1 packet from " + at + " that replayed"),
            std::string::npos)
      << warnings;
}

TEST(LinkRobot, AHijackerWithoutTheKeyIsNeverAdopted) {
  // The attack of a local user: watch for the robot's socket and send commands first. Without
  // the key they are refused; the agent that comes later is the one served.
  const RobotSetup setup = robot1();
  const int n = setup.dof();
  RobotProcess robot({});
  const std::uint16_t port = robot.port();
  ASSERT_NE(port, 0);
  UdpEndpoint hijacker;
  const LinkKey guessed = generate_link_key();
  for (int i = 0; i < 500; ++i) {
    LinkCommandPacket c;
    c.robot_id = 1;
    c.session_id = 99;
    c.sequence = 0;
    c.counter = std::uint64_t(i + 1);
    c.flags = i == 0 ? command_flags::kQuery : 0;
    c.tau = Eigen::VectorXd::Constant(n, 40.0);
    const auto bytes = command_bytes(c, guessed);
    hijacker.send_to(UdpAddress::loopback(port), bytes.data(), bytes.size());
  }
  std::vector<std::uint8_t> buffer(kLinkMaxPacketSize);
  EXPECT_EQ(hijacker.receive(buffer.data(), buffer.size(), std::chrono::milliseconds(300)).status,
            UdpStatus::Timeout)
      << "the robot answered the hijacker";

  LinkRobot link(1, n, UdpAddress::loopback(port), test_key(), 5.0);
  ASSERT_TRUE(link.configure(setup.step).ok());
  ASSERT_TRUE(link.activate().ok());
  AnalyticSampledArm reference(setup.model, setup.true_parameters, setup.q0, setup.v0,
                               physics_substeps(setup.step, setup.hardware.physics_step));
  ASSERT_TRUE(reference.configure(setup.step).ok());
  ASSERT_TRUE(reference.activate().ok());
  JointMeasurement got, want;
  const Eigen::VectorXd tau = Eigen::VectorXd::Constant(n, 0.5);
  for (int k = 0; k < 50; ++k) {
    ASSERT_TRUE(link.write(tau).ok());
    ASSERT_TRUE(reference.write(tau).ok());
  }
  ASSERT_TRUE(link.read(got).ok());
  ASSERT_TRUE(reference.read(want).ok());
  EXPECT_TRUE(bit_equal(got.q, want.q)) << "the hijacker's torque reached the arm";
  ASSERT_TRUE(link.deactivate().ok());
  ASSERT_TRUE(robot.wait_exit(10.0));
  const nlohmann::json c = robot.counters();
  EXPECT_EQ(c["agent"].get<std::string>(), link.local_address().to_string());
  // A burst of 500 may overflow the socket's buffer: every one that arrived was refused.
  const int refused = c["rejected_by_reason"]["bad_mac"].get<int>();
  EXPECT_GT(refused, 0);
  EXPECT_EQ(c["accepted"].get<int>(), 50);
  EXPECT_EQ(c["warnings"][0].get<std::string>(),
            "robot 1 refused " + std::to_string(refused) + " packets from " +
                hijacker.local().to_string() + " without a valid MAC");
}
