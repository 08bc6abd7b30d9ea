// The distributed runtime's transport-free decisions: grant windows, history bounds, run ids.
#include <fcntl.h>
#include <fnmatch.h>
#include <gtest/gtest.h>
#include <malloc.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "consensus/dds/dds.hpp"
#include "consensus/dds/security.hpp"
#include "consensus/run/discovery.hpp"
#include "consensus/run/process.hpp"
#include "consensus/run/window.hpp"
#include "consensus/scenario/scenario.hpp"
#include "consensus/session/session.hpp"

namespace {

using consensus::scenario::load_scenario_file;
using namespace consensus::run;
using consensus::session::connection_xml;
using consensus::session::Session;

consensus::scenario::Scenario paper(const std::string& name) {
  return load_scenario_file(std::string(CONSENSUS_SOURCE_DIR) + "/launch/scenarios/" + name +
                            ".yaml");
}

TEST(Runtime, AutomaticWindowIsTheSmallestDelayWithAFloor) {
  // Zero delays (case 1) and short delays (20 steps) get the flow-control floor; 1000-step
  // delays are lookahead on their own.
  EXPECT_EQ(automatic_window(paper("paper-case1")), kFlowControlFloor);
  EXPECT_EQ(automatic_window(paper("paper-case2-T0.02")),
            std::max<std::int64_t>(20, kFlowControlFloor));
  EXPECT_EQ(automatic_window(paper("paper-case2-T1")),
            std::max<std::int64_t>(1000, kFlowControlFloor));
}

TEST(Runtime, RequestedWindowWins) {
  const auto s = paper("paper-case1");
  EXPECT_EQ(resolve_window(s, 1), 1);
  EXPECT_EQ(resolve_window(s, 7), 7);
  EXPECT_EQ(resolve_window(s, 0), automatic_window(s));
}

TEST(Runtime, SampleHistoryCoversTwoWindowsAndTheLargestDelay) {
  const auto s = paper("paper-case2-T1");  // delays of 1000 steps
  EXPECT_GE(sample_history_limit(s, 1), 2 * 1 + 1000);
  EXPECT_GE(sample_history_limit(s, 1000), 2 * 1000 + 1000);
  EXPECT_LT(sample_history_limit(s, 1000), 2 * 1000 + 1000 + 1000);  // bounded, not "all"
}

TEST(Runtime, RunIdFromTheScenarioUnlessGiven) {
  const auto a = paper("paper-case1"), b = paper("paper-case2-T1");
  EXPECT_EQ(resolve_run_id(Connection{}, a), resolve_run_id(Connection{}, a));
  EXPECT_NE(resolve_run_id(Connection{}, a), resolve_run_id(Connection{}, b));
  EXPECT_NE(resolve_run_id(Connection{}, a), 0u);
  Connection given;
  given.run_id = 42;
  EXPECT_EQ(resolve_run_id(given, a), 42u);
}

TEST(Runtime, DefaultConnectionStaysOnLoopbackAndIsTaggedByRun) {
  const std::string xml = connection_xml(Connection{}, 0xabcdef);
  EXPECT_NE(xml.find("<NetworkInterface name=\"lo\""), std::string::npos) << xml;
  EXPECT_NE(xml.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("127.0.0.1"), std::string::npos) << xml;
  EXPECT_NE(xml.find(run_tag(0xabcdef)), std::string::npos) << xml;
  EXPECT_EQ(run_tag(0xabcdef), "consensus-0000000000abcdef");
}

TEST(Runtime, SampleTopicsArePerEdgeAndSecuredAsSampleTopics) {
  EXPECT_EQ(consensus::dds::wire::sample_topic_name(5, 6), "consensus_AgentSample_r5_to_r6");
  EXPECT_NE(consensus::dds::wire::sample_topic_name(1, 2),
            consensus::dds::wire::sample_topic_name(2, 1));
  EXPECT_NE(consensus::dds::wire::sample_topic_name(1, 23),
            consensus::dds::wire::sample_topic_name(12, 3));
  // A secure run's governance gives the sample topics their own rule (no submessage MAC); it
  // must still match them, or they would fall under the control topics' "*" rule.
  const std::string governance = consensus::dds::governance_xml();
  const std::string open = "<topic_expression>", close = "</topic_expression>";
  const std::size_t at = governance.find(open);
  ASSERT_NE(at, std::string::npos) << governance;
  const std::string first_rule =
      governance.substr(at + open.size(), governance.find(close, at) - at - open.size());
  EXPECT_EQ(fnmatch(first_rule.c_str(), consensus::dds::wire::sample_topic_name(12, 3).c_str(), 0),
            0)
      << first_rule;
  EXPECT_NE(fnmatch(first_rule.c_str(), consensus::dds::wire::kGrantTopic, 0), 0) << first_rule;
}

// Called on a thread of its own, so that the test process keeps its policy. Cyclone's threads
// are created after the call and must inherit it.
// A peer silent for a participant lease is dropped by DDS, and a stalled one matched again has
// lost the samples in flight on its streams: so no lease may expire before the clock declares
// a silent robot dead by name (docs/architecture.md, "Topics and QoS"). The lease of before
// (1 s against a 1.5 s silence limit) let a 1.1 s stall fail a run on a stream that skipped
// samples (bench/repro_stall_lease.sh).
TEST(Runtime, NoLeaseExpiresBeforeTheClockNamesASilentRobot) {
  for (int robots : {1, 6, 24, 25, 64, 128, 1000}) {
    EXPECT_GE(scaled_lease_duration(robots), scaled_silence_limit(robots) + kLeaseBeyondSilence)
        << robots << " robots";
  }
  EXPECT_EQ(scaled_lease_duration(6), std::chrono::milliseconds(2000));
}

TEST(Runtime, BatchSchedulingIsInheritedByLaterThreads) {
  int caller = -1, created = -1;
  bool granted = false;
  std::thread([&] {
    granted = consensus::run::use_batch_scheduling();
    caller = sched_getscheduler(0);
    std::thread([&] { created = sched_getscheduler(0); }).join();
  }).join();
  ASSERT_TRUE(granted);
  EXPECT_EQ(caller, SCHED_BATCH);
  EXPECT_EQ(created, SCHED_BATCH);
  EXPECT_EQ(sched_getscheduler(0), SCHED_OTHER);  // the test's own thread is untouched
}

// In a child process (the setting is process-wide): 10 MB in 100 kB blocks, then an 8 MB
// buffer, each allocated, written and freed again. With glibc's defaults the heap is trimmed
// after the blocks and the buffer is an mmap of its own (the control); after keep_freed_memory
// both stay in the process's free lists. Returns the free heap bytes left.
std::size_t free_heap_after_bursts(bool keep) {
  int pipe_fds[2];
  EXPECT_EQ(pipe(pipe_fds), 0);
  const pid_t child = fork();
  if (child == 0) {
    if (keep) consensus::run::keep_freed_memory();
    auto touch = [](char* block, std::size_t size) {
      std::memset(block, 1, size);
      asm volatile("" : : "g"(block) : "memory");  // the allocation may not be optimised away
    };
    char* blocks[100];  // on the stack: nothing else allocated between the blocks
    for (char*& block : blocks) {
      block = static_cast<char*>(std::malloc(100 << 10));
      touch(block, 100 << 10);
    }
    for (int i = 99; i >= 0; --i) std::free(blocks[i]);
    // After the blocks: freeing an mmap'd chunk raises glibc's thresholds (its own heuristic).
    char* large = static_cast<char*>(std::malloc(8 << 20));
    touch(large, 8 << 20);
    std::free(large);
    const std::size_t left = mallinfo2().fordblks;
    _exit(write(pipe_fds[1], &left, sizeof left) == sizeof left ? 0 : 1);
  }
  close(pipe_fds[1]);
  std::size_t left = 0;
  EXPECT_EQ(read(pipe_fds[0], &left, sizeof left), ssize_t(sizeof left));
  close(pipe_fds[0]);
  int status = 0;
  waitpid(child, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  return left;
}

TEST(Runtime, FreedMemoryStaysInTheProcess) {
  EXPECT_LT(free_heap_after_bursts(false), std::size_t(1) << 20);  // trimmed: the default
  EXPECT_GE(free_heap_after_bursts(true), std::size_t(9) << 20);
}

TEST(Runtime, MissingScenarioIsReportedNotThrown) {
  EXPECT_FALSE(load_scenario_or_log("/nonexistent/scenario.yaml", "test").has_value());
}

}  // namespace

// Local runs' port blocks (docs/architecture.md): inside the reserved range, disjoint while held
// (also for the same spread, i.e. two launches with one run id), a port another program holds is
// skipped, and a released block can be had again.
TEST(PortReservation, BlocksAreDisjointSkipHeldPortsAndComeBack) {
  using consensus::run::PortReservation;
  const int count = 2 * (64 + 1);
  std::optional<int> first_a;
  {
    PortReservation a(count, 12345);
    PortReservation b(count, 12345);
    first_a = a.first_port();
    for (const PortReservation* r : {&a, &b}) {
      EXPECT_GE(r->first_port(), consensus::dds::kReservedPortFirst);
      EXPECT_LE(r->first_port() + count - 1, consensus::dds::kReservedPortLast);
      EXPECT_EQ((r->first_port() - consensus::dds::kReservedPortFirst) % PortReservation::kPortUnit,
                0);
    }
    EXPECT_TRUE(a.first_port() + count <= b.first_port() ||
                b.first_port() + count <= a.first_port())
        << a.first_port() << " and " << b.first_port();
  }
  // Another program holds a port of that block now: the next reservation avoids it.
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = htons(std::uint16_t(*first_a + 3));
  const bool held = ::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
  {
    PortReservation c(count, 12345);
    if (held) {
      EXPECT_TRUE(*first_a + 3 < c.first_port() || *first_a + 3 >= c.first_port() + count);
      EXPECT_FALSE(consensus::run::udp_port_holders(*first_a + 3).empty());
    }
  }
  ::close(fd);
  EXPECT_THROW(PortReservation(consensus::dds::kReservedPortLast, 1), std::runtime_error);
}

// The port locks live in the user's own folder: made 0700, tightened if looser, never reached
// through a symbolic link; a lock's holder is named from /proc/locks.
TEST(PortLockFolder, PrivateNoSymlinkAndHoldersNamed) {
  const std::string base = ::testing::TempDir() + "consensus-locks-" + std::to_string(::getpid());
  std::string runtime = base + "/runtime";
  ASSERT_EQ(::system(("rm -rf '" + base + "' && mkdir -p -m 700 '" + runtime + "'").c_str()), 0);
  const char* saved = std::getenv("XDG_RUNTIME_DIR");
  const std::string saved_value = saved ? saved : "";
  ::setenv("XDG_RUNTIME_DIR", runtime.c_str(), 1);
  struct stat info {};
  {
    const LockFolder folder = open_port_lock_folder();
    EXPECT_EQ(folder.path, runtime + "/consensus-dds-ports");
    ASSERT_EQ(::fstat(folder.fd, &info), 0);
    EXPECT_EQ(info.st_mode & 07777, 0700u);
    ::close(folder.fd);
  }
  ASSERT_EQ(::chmod((runtime + "/consensus-dds-ports").c_str(), 0755), 0);
  {
    const LockFolder folder = open_port_lock_folder();
    ASSERT_EQ(::fstat(folder.fd, &info), 0);
    EXPECT_EQ(info.st_mode & 07777, 0700u);  // tightened

    // Another process's lock on a lock file is named with its pid.
    const std::string lock = folder.path + "/3000";
    const int held = ::open(lock.c_str(), O_CREAT | O_RDONLY | O_CLOEXEC, 0600);
    ASSERT_GE(held, 0);
    const pid_t holder = ::fork();
    if (holder == 0) {
      const int fd = ::open(lock.c_str(), O_RDONLY);
      ::flock(fd, LOCK_EX);
      ::pause();
      ::_exit(0);
    }
    std::string holders;
    for (int i = 0; i < 200 && holders.empty(); ++i) {
      holders = lock_holders(held);
      if (holders.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    EXPECT_NE(holders.find("pid " + std::to_string(holder)), std::string::npos) << holders;
    ::kill(holder, SIGKILL);
    ::waitpid(holder, nullptr, 0);
    EXPECT_EQ(lock_holders(held), "");
    ::close(held);
    ::close(folder.fd);
  }
  // A symbolic link in its place (planted): refused, not followed.
  ASSERT_EQ(::system(("rm -rf '" + runtime + "/consensus-dds-ports' && mkdir '" + base +
                      "/elsewhere' && ln -s '" + base + "/elsewhere' '" + runtime +
                      "/consensus-dds-ports'")
                         .c_str()),
            0);
  try {
    (void)open_port_lock_folder();
    ADD_FAILURE() << "a symlinked lock folder was used";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is a symbolic link"), std::string::npos) << e.what();
  }
  if (saved)
    ::setenv("XDG_RUNTIME_DIR", saved_value.c_str(), 1);
  else
    ::unsetenv("XDG_RUNTIME_DIR");
  ASSERT_EQ(::system(("rm -rf '" + base + "'").c_str()), 0);
}
