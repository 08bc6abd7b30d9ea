// Tests of the DDS layer (idl/dds). Every domain is created from a generated loopback config
// with a Tag unique to the test, never from CYCLONEDDS_URI; ExternalDomainId lets several
// domains of this one process talk over loopback UDP as separate processes would. Every wait
// is bounded (a few seconds at most), so no test can hang.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <regex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "consensus/dds/dds.hpp"

// The layer's public headers (and the generated wire header) must not drag dds.h in.
#ifdef DDS_H
#error "consensus/dds public headers include dds/dds.h"
#endif

namespace {

namespace cdds = consensus::dds;
namespace wire = consensus::dds::wire;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

constexpr auto kMatchTimeout = 5s;

// pid + counter: unique across concurrent test processes and across tests (and --gtest_repeat)
// of this one, and short enough for the 64-character tag limit.
std::string unique_tag() {
  static int counter = 0;
  return "test_dds_" + std::to_string(::getpid()) + "_" + std::to_string(++counter);
}

// Network domain id shared by the in-process domains; derived from the pid so concurrent test
// processes (ctest -j) and other users of the machine rarely share ports.
std::uint32_t external_domain_id() { return 20 + static_cast<std::uint32_t>(::getpid()) % 200; }

std::string loopback_xml(const std::string& tag,
                         std::uint32_t watermark = cdds::NetworkConfig{}.writer_history_watermark) {
  cdds::NetworkConfig c;  // lo, peer 127.0.0.1
  c.tag = tag;
  // Room for a distributed run of another test that lands in the same domain.
  c.max_participant_index = 48;
  c.external_domain_id = external_domain_id();
  c.writer_history_watermark = watermark;
  return cdds::cyclone_xml(c);
}

// One "process": a domain (local id unique in this process) and a participant in it.
struct Node {
  Node(std::uint32_t local_id, const std::string& xml)
      : domain(local_id, xml), participant(domain) {}
  cdds::Domain domain;
  cdds::Participant participant;
};

// Two nodes and one AgentSample stream from a's writer to b's reader, both with `qos`.
struct SampleLink {
  SampleLink(const std::string& xml, const cdds::Qos& qos)
      : a(1, xml),
        b(2, xml),
        ta(a.participant, wire::kAgentSampleTopic),
        tb(b.participant, wire::kAgentSampleTopic),
        w(a.participant, ta, qos),
        r(b.participant, tb, qos) {}
  /// Both ends have discovered each other (within kMatchTimeout).
  bool matched() {
    return cdds::wait_for_publication_matched(w, 1, kMatchTimeout) &&
           cdds::wait_for_subscription_matched(r, 1, kMatchTimeout);
  }
  Node a, b;
  cdds::Topic<wire::AgentSample> ta, tb;
  cdds::Writer<wire::AgentSample> w;
  cdds::Reader<wire::AgentSample> r;
};

struct ReceivedSample {
  std::int32_t robot;
  std::int64_t step;
  double t;
  std::vector<double> q, vhat, qdot_r;
  std::uint64_t instance;
};

// Takes samples until `count` have arrived or the deadline passes.
std::vector<ReceivedSample> receive(cdds::Participant& p, cdds::Reader<wire::AgentSample>& r,
                                    std::size_t count, std::chrono::nanoseconds timeout) {
  cdds::WaitSet ws(p);
  cdds::ReadCondition rc(r);
  ws.attach(rc, 1);
  std::vector<ReceivedSample> got;
  const auto deadline = Clock::now() + timeout;
  while (got.size() < count && ws.wait_until(deadline)) {
    r.take([&](const wire::AgentSample& s, const cdds::SampleInfo& info) {
      got.push_back({s.robot, s.step, s.t, wire::to_vector(s.q), wire::to_vector(s.vhat),
                     wire::to_vector(s.qdot_r), info.instance_handle});
    });
  }
  return got;
}

void write_sample(cdds::Writer<wire::AgentSample>& w, std::int32_t robot, std::int64_t step,
                  const std::vector<double>& q, const std::vector<double>& vhat,
                  const std::vector<double>& qdot_r) {
  wire::AgentSample s = wire::make_agent_sample(42, robot, step, step * 1e-3, q.data(), vhat.data(),
                                                qdot_r.data(), q.size());
  s.vhat = wire::borrow(vhat);  // lengths may differ from q in these tests
  s.qdot_r = wire::borrow(qdot_r);
  w.write(s);
}

// ---------------------------------------------------------------------------------------------
// Config generation

TEST(DdsConfig, DefaultIsLoopbackUnicastOnly) {
  cdds::NetworkConfig c;
  c.tag = "run_1-A";
  const std::string xml = cdds::cyclone_xml(c);
  EXPECT_NE(xml.find("<NetworkInterface name=\"lo\" multicast=\"false\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos);
  EXPECT_NE(xml.find("<ParticipantIndex>auto</ParticipantIndex>"), std::string::npos);
  EXPECT_NE(xml.find("<MaxAutoParticipantIndex>16</MaxAutoParticipantIndex>"), std::string::npos);
  EXPECT_NE(xml.find("<Peer address=\"127.0.0.1\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<Tag>run_1-A</Tag>"), std::string::npos);
  EXPECT_NE(xml.find("<LeaseDuration>1000ms</LeaseDuration>"), std::string::npos);
  EXPECT_NE(xml.find("<Domain id=\"any\">"), std::string::npos);
  EXPECT_EQ(xml.find("ExternalDomainId"), std::string::npos);
  EXPECT_EQ(xml.find("multicast=\"true\""), std::string::npos);
  EXPECT_EQ(xml.find("<AllowMulticast>true"), std::string::npos);
}

TEST(DdsConfig, FieldsAreRendered) {
  cdds::NetworkConfig c;
  c.network_interface = "127.0.0.1";
  c.peers = {"127.0.0.1", "10.23.0.2"};
  c.max_participant_index = cdds::participant_index_for(7, 3);
  c.lease_duration = 250ms;
  c.external_domain_id = 7;
  const std::string xml = cdds::cyclone_xml(c);
  EXPECT_NE(xml.find("<NetworkInterface address=\"127.0.0.1\""), std::string::npos);
  EXPECT_NE(xml.find("<Peer address=\"10.23.0.2\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<MaxAutoParticipantIndex>10</MaxAutoParticipantIndex>"), std::string::npos);
  EXPECT_NE(xml.find("<LeaseDuration>250ms</LeaseDuration>"), std::string::npos);
  EXPECT_NE(xml.find("<ExternalDomainId>7</ExternalDomainId>"), std::string::npos);
  EXPECT_EQ(xml.find("<Tag>"), std::string::npos);  // empty tag: element omitted
  // Cyclone's own heartbeat interval unless a run asks for another one.
  EXPECT_NE(xml.find("<HeartbeatInterval>100ms</HeartbeatInterval>"), std::string::npos);
  c.heartbeat_interval = cdds::kLocalLockstepHeartbeat;
  EXPECT_NE(cdds::cyclone_xml(c).find("<HeartbeatInterval>500ms</HeartbeatInterval>"),
            std::string::npos);
  // Exits do not wait Cyclone's second for acks nobody needs.
  EXPECT_NE(xml.find("<WriterLingerDuration>50ms</WriterLingerDuration>"), std::string::npos);
}

TEST(DdsConfig, WriterHistoryWatermarkIsFixedNotAdaptive) {
  cdds::NetworkConfig c;
  c.writer_history_watermark = 300000;
  const std::string xml = cdds::cyclone_xml(c);
  EXPECT_NE(xml.find("<WhcHigh>300000B</WhcHigh>"), std::string::npos);
  // Cyclone starts a writer at WhcHighInit whether or not the watermark adapts.
  EXPECT_NE(xml.find("<WhcHighInit>300000B</WhcHighInit>"), std::string::npos);
  EXPECT_NE(xml.find("<WhcAdaptive>false</WhcAdaptive>"), std::string::npos);
  for (std::uint32_t bad : {1000u, (1u << 30) + 1}) {
    c.writer_history_watermark = bad;
    EXPECT_THROW(cdds::validate(c), std::invalid_argument) << bad;
  }
}

TEST(DdsConfig, ValidationRejectsBadInput) {
  auto rejects = [](auto mutate) {
    cdds::NetworkConfig c;
    mutate(c);
    EXPECT_THROW(cdds::validate(c), std::invalid_argument);
    EXPECT_THROW(cdds::cyclone_xml(c), std::invalid_argument);
  };
  rejects([](cdds::NetworkConfig& c) { c.network_interface = ""; });
  rejects([](cdds::NetworkConfig& c) { c.network_interface = "lo\"/><x"; });
  rejects([](cdds::NetworkConfig& c) { c.network_interface = "239.1.2.3"; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"224.0.0.1"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"127.0.0.1", "239.255.0.1"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"255.255.255.255"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"localhost"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"127.0.0.256"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"127.0.0"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"127.0.0.1:0"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"127.0.0.1:65536"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"127.0.0.1:"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"127.0.0.1:74x0"}; });
  rejects([](cdds::NetworkConfig& c) { c.peers = {"239.0.0.1:7410"}; });
  rejects([](cdds::NetworkConfig& c) { c.participant_index = -1; });
  rejects([](cdds::NetworkConfig& c) { c.participant_index = 120; });
  rejects([](cdds::NetworkConfig& c) { c.own_port = 1023; });
  rejects([](cdds::NetworkConfig& c) { c.own_port = 65535; });
  rejects([](cdds::NetworkConfig& c) {
    c.own_port = 3000;
    c.participant_index = 1;
  });
  rejects([](cdds::NetworkConfig& c) {
    c.own_port = 3000;
    c.ephemeral_ports = true;
  });
  rejects([](cdds::NetworkConfig& c) { c.tag = "has space"; });
  rejects([](cdds::NetworkConfig& c) { c.tag = "x<y"; });
  rejects([](cdds::NetworkConfig& c) { c.tag = "${HOME}"; });
  rejects([](cdds::NetworkConfig& c) { c.tag = std::string(65, 'a'); });
  rejects([](cdds::NetworkConfig& c) { c.max_participant_index = 0; });
  rejects([](cdds::NetworkConfig& c) { c.max_participant_index = 120; });
  rejects([](cdds::NetworkConfig& c) { c.lease_duration = 0ms; });
  rejects([](cdds::NetworkConfig& c) { c.external_domain_id = 231; });
  rejects([](cdds::NetworkConfig& c) { c.fragment_size = 512; });
  rejects([](cdds::NetworkConfig& c) { c.max_message_size = 70000; });
  rejects([](cdds::NetworkConfig& c) {
    c.max_message_size = 8000;
    c.fragment_size = 16000;
  });

  cdds::NetworkConfig ok;
  ok.peers = {"223.255.255.255", "240.0.0.1", "127.0.0.1"};  // just outside 224.0.0.0/4
  ok.tag = "Az09_-";
  EXPECT_NO_THROW(cdds::validate(ok));
  EXPECT_THROW(cdds::participant_index_for(0), std::invalid_argument);
  EXPECT_EQ(cdds::participant_index_for(7), 11);
}

TEST(DdsConfig, GraphDiscoveryFixesTheIndexAndListsOnlyThePeers) {
  EXPECT_EQ(cdds::discovery_port(0, 0), 7410);
  EXPECT_EQ(cdds::discovery_port(3, 5), 7400 + 750 + 10 + 10);
  EXPECT_THROW(cdds::discovery_port(231, 0), std::invalid_argument);
  cdds::NetworkConfig base;
  base.tag = "t";
  cdds::NetworkConfig c = cdds::graph_discovery_config(
      base, {{"127.0.0.1", cdds::discovery_port(2, 0)}, {"10.0.0.2", cdds::discovery_port(2, 3)}});
  c.participant_index = 4;
  const std::string xml = cdds::cyclone_xml(c);
  EXPECT_NE(xml.find("<ParticipantIndex>4</ParticipantIndex>"), std::string::npos);
  EXPECT_NE(xml.find("<Peer address=\"127.0.0.1:7910\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<Peer address=\"10.0.0.2:7916\"/>"), std::string::npos);
  EXPECT_EQ(xml.find("<Peer address=\"127.0.0.1\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos);
}

TEST(DdsConfig, OwnPortAndEphemeralPorts) {
  cdds::NetworkConfig c;
  c.tag = "t";
  c.own_port = 3010;
  std::string xml = cdds::cyclone_xml(c);
  EXPECT_NE(xml.find("<ParticipantIndex>0</ParticipantIndex>"), std::string::npos);
  EXPECT_NE(xml.find("<Base>3010</Base>"), std::string::npos);
  EXPECT_NE(xml.find("<DomainGain>0</DomainGain>"), std::string::npos);
  EXPECT_NE(xml.find("<UnicastMetaOffset>0</UnicastMetaOffset>"), std::string::npos);
  EXPECT_NE(xml.find("<UnicastDataOffset>1</UnicastDataOffset>"), std::string::npos);
  c.own_port.reset();
  c.ephemeral_ports = true;
  xml = cdds::cyclone_xml(c);
  EXPECT_NE(xml.find("<ParticipantIndex>none</ParticipantIndex>"), std::string::npos);
  EXPECT_EQ(xml.find("<Ports>"), std::string::npos);
}

// Cyclone takes the port layout as written: a domain with own_port P listens on P and P + 1 and
// an ephemeral-port participant that names P as its only peer matches it (the run's tools).
TEST(DdsLayer, OwnPortDomainListensThereAndAnEphemeralPeerMatchesIt) {
  const int port = 3000 + 2 * int(::getpid() % 2000);  // inside the reserved range
  cdds::NetworkConfig fixed;
  fixed.tag = unique_tag();
  fixed.own_port = port;
  fixed.external_domain_id = external_domain_id();             // one network domain for both
  fixed.peers = {"127.0.0.1:" + std::to_string(port + 4000)};  // nobody: it learns the tool
  cdds::NetworkConfig tool = fixed;
  tool.own_port.reset();
  tool.ephemeral_ports = true;
  tool.peers = {"127.0.0.1:" + std::to_string(port)};
  Node a(91, cdds::cyclone_xml(fixed));
  for (int p : {port, port + 1}) {  // held now: a second bind fails
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    address.sin_port = htons(std::uint16_t(p));
    EXPECT_NE(::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address), 0) << p;
    ::close(fd);
  }
  Node b(92, cdds::cyclone_xml(tool));
  cdds::Topic<wire::Hello> ta(a.participant, wire::kHelloTopic);
  cdds::Topic<wire::Hello> tb(b.participant, wire::kHelloTopic);
  cdds::Writer<wire::Hello> w(a.participant, ta, cdds::qos::control());
  cdds::Reader<wire::Hello> r(b.participant, tb, cdds::qos::control());
  EXPECT_TRUE(cdds::wait_for_publication_matched(w, 1, kMatchTimeout));
  EXPECT_TRUE(cdds::wait_for_subscription_matched(r, 1, kMatchTimeout));
}

TEST(DdsConfig, LargeLoopbackFragmentsAreRenderedAndAccepted) {
  cdds::NetworkConfig c;
  c.tag = unique_tag();
  c.max_message_size = 65000;
  c.fragment_size = 16000;
  const std::string xml = cdds::cyclone_xml(c);
  EXPECT_NE(xml.find("<MaxMessageSize>65000B</MaxMessageSize>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<FragmentSize>16000B</FragmentSize>"), std::string::npos) << xml;
  EXPECT_EQ(cdds::cyclone_xml(cdds::NetworkConfig{}).find("FragmentSize"), std::string::npos);
  std::optional<Node> node;
  EXPECT_NO_THROW(node.emplace(1, xml));  // Cyclone accepts it
}

TEST(DdsConfig, GeneratedConfigIsAcceptedAndEnvironmentIgnored) {
  // A broken CYCLONEDDS_URI must not matter: the domain is created from the explicit config.
  const char* old = std::getenv("CYCLONEDDS_URI");
  const std::optional<std::string> saved = old ? std::optional<std::string>(old) : std::nullopt;
  ::setenv("CYCLONEDDS_URI", "file:///nonexistent/cyclonedds.xml", 1);
  std::optional<Node> node;
  EXPECT_NO_THROW(node.emplace(1, loopback_xml(unique_tag())));
  node.reset();
  if (saved) {
    ::setenv("CYCLONEDDS_URI", saved->c_str(), 1);
  } else {
    ::unsetenv("CYCLONEDDS_URI");
  }
}

// ---------------------------------------------------------------------------------------------
// Errors

TEST(DdsLayer, InvalidOperationThrowsErrorWithReturnCode) {
  const std::string xml = loopback_xml(unique_tag());
  Node a(1, xml);
  try {
    cdds::Domain again(1, xml);  // a domain id exists once per process
    FAIL() << "second dds_create_domain succeeded";
  } catch (const cdds::Error& e) {
    EXPECT_EQ(e.code(), cdds::retcode::kPreconditionNotMet);
    EXPECT_EQ(e.code_text(), cdds::retcode_text(cdds::retcode::kPreconditionNotMet));
    EXPECT_NE(e.operation().find("dds_create_domain"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find(e.code_text()), std::string::npos);
  }
  try {
    cdds::Topic<wire::Grant> bad(a.participant, "no-dashes-allowed");
    FAIL() << "invalid topic name accepted";
  } catch (const cdds::Error& e) {
    EXPECT_EQ(e.code(), cdds::retcode::kBadParameter);
    EXPECT_NE(e.operation().find("no-dashes-allowed"), std::string::npos);
  }
  EXPECT_THROW(cdds::Domain(2, ""), cdds::Error);  // empty config would mean Cyclone defaults

  cdds::Domain moved_from = std::move(a.domain);
  EXPECT_FALSE(a.domain);
  EXPECT_THROW(cdds::Participant{a.domain}, cdds::Error);  // never an implicit default domain
}

// ---------------------------------------------------------------------------------------------
// Data exchange

TEST(DdsLayer, TwoParticipantsExchangeSequencesIntact) {
  const std::string xml = loopback_xml(unique_tag());
  const cdds::Qos qos = cdds::qos::sample_stream_lossless(64);
  SampleLink link(xml, qos);
  Node& b = link.b;
  auto& w = link.w;
  auto& r = link.r;
  ASSERT_TRUE(link.matched());
  EXPECT_EQ(cdds::publication_matched(w).current_count, 1u);

  const std::vector<double> q2{0.9, -0.5}, v2{1e-300, -0.0}, r2{10.2, -7.8};
  const std::vector<double> q3{0.1, 0.2, 0.3}, v3{-1.5, 2.5, 3.25}, r3{4.0, 5.0, 6.0};
  write_sample(w, 3, 1, q2, v2, r2);
  write_sample(w, 3, 2, q3, v3, r3);
  EXPECT_TRUE(cdds::wait_for_acks(w, kMatchTimeout));

  const auto got = receive(b.participant, r, 2, kMatchTimeout);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].robot, 3);
  EXPECT_EQ(got[0].step, 1);
  EXPECT_EQ(got[0].t, 1 * 1e-3);
  EXPECT_EQ(got[0].q, q2);
  EXPECT_EQ(got[0].vhat, v2);
  EXPECT_TRUE(std::signbit(got[0].vhat[1]));  // bit-exact, even -0.0
  EXPECT_EQ(got[0].qdot_r, r2);
  EXPECT_EQ(got[1].step, 2);
  EXPECT_EQ(got[1].q, q3);
  EXPECT_EQ(got[1].vhat, v3);
  EXPECT_EQ(got[1].qdot_r, r3);
}

void expect_stream_lossless_in_order(const cdds::Qos& qos, bool concurrent) {
  constexpr int kCount = 1000;
  const std::string xml = loopback_xml(unique_tag());
  SampleLink link(xml, qos);
  Node& b = link.b;
  auto& w = link.w;
  auto& r = link.r;
  ASSERT_TRUE(link.matched());

  std::exception_ptr writer_error;
  auto write_all = [&] {
    try {
      const std::vector<double> q{0.0, 0.0};
      for (int k = 0; k < kCount; ++k) {
        const std::vector<double> qk{double(k), -double(k)};
        write_sample(w, 5, k, qk, q, q);
      }
    } catch (...) {
      writer_error = std::current_exception();
    }
  };
  std::thread writer;
  if (concurrent) {
    writer = std::thread(write_all);  // back pressure: the reader drains while it writes
  } else {
    write_all();
    EXPECT_TRUE(cdds::wait_for_acks(w, kMatchTimeout));
  }
  const auto got = receive(b.participant, r, kCount, 20s);
  if (writer.joinable()) writer.join();
  if (writer_error) std::rethrow_exception(writer_error);

  ASSERT_EQ(got.size(), std::size_t(kCount));
  for (int k = 0; k < kCount; ++k) {
    ASSERT_EQ(got[k].step, k);
    ASSERT_EQ(got[k].q[0], double(k));
  }
  EXPECT_EQ(cdds::sample_lost(r).total_count, 0u);
}

TEST(DdsLayer, KeepAllWithBackPressureDelivers1000InOrder) {
  // Per-robot bound far below the sample count: only back pressure can avoid losses.
  expect_stream_lossless_in_order(cdds::qos::sample_stream_lossless(16), true);
}

// What the agents do: a listener on b takes each sample in Cyclone's receive thread and relays
// it at once on a writer of the listener profile, from inside the callback, back to a. 1000
// such relays (each waiting for the previous one) must neither lose nor block anything, and
// after the listener is gone no call happens.
TEST(DdsLayer, ListenerTakesAndWritesInTheReceiveThread) {
  constexpr int kCount = 1000;
  const std::string xml = loopback_xml(unique_tag(), 128u << 10);
  const cdds::Qos reader_qos = cdds::qos::sample_stream_lossless(16);
  const cdds::Qos writer_qos = cdds::qos::sample_stream_lossless_writer();
  Node a(1, xml), b(2, xml);
  cdds::Topic<wire::AgentSample> out_a(a.participant, "relay_out"),
      out_b(b.participant, "relay_out");
  cdds::Topic<wire::AgentSample> back_a(a.participant, "relay_back"),
      back_b(b.participant, "relay_back");
  cdds::Writer<wire::AgentSample> w(a.participant, out_a, writer_qos);
  cdds::Reader<wire::AgentSample> r(b.participant, out_b, reader_qos);
  cdds::Writer<wire::AgentSample> relay(b.participant, back_b, writer_qos);
  cdds::Reader<wire::AgentSample> back(a.participant, back_a, reader_qos);
  ASSERT_TRUE(cdds::wait_for_publication_matched(w, 1, kMatchTimeout));
  ASSERT_TRUE(cdds::wait_for_publication_matched(relay, 1, kMatchTimeout));
  ASSERT_TRUE(cdds::wait_for_subscription_matched(r, 1, kMatchTimeout));
  ASSERT_TRUE(cdds::wait_for_subscription_matched(back, 1, kMatchTimeout));

  std::mutex mutex;
  std::vector<std::int64_t> relayed;
  std::atomic<int> calls{0};
  std::string error;
  const std::thread::id test_thread = std::this_thread::get_id();
  bool other_thread = true;
  auto listener = std::make_unique<cdds::DataAvailableListener>(r, [&] {
    std::lock_guard<std::mutex> lock(mutex);
    ++calls;
    other_thread &= std::this_thread::get_id() != test_thread;
    try {
      r.take([&](const wire::AgentSample& s) {
        relayed.push_back(s.step);
        const std::vector<double> q = wire::to_vector(s.q);
        write_sample(relay, s.robot, s.step, q, q, q);
      });
    } catch (const std::exception& e) {
      error = e.what();
    }
  });
  const std::vector<double> zero{0.0, 0.0};
  for (int k = 0; k < kCount; ++k) {
    write_sample(w, 3, k, {double(k), 0.5}, zero, zero);
    const auto got = receive(a.participant, back, 1, 5s);  // the relay of step k
    ASSERT_EQ(got.size(), 1u) << "step " << k;
    ASSERT_EQ(got[0].step, k);
    ASSERT_EQ(got[0].q[0], double(k));
  }
  listener.reset();
  const int calls_before = calls.load();
  write_sample(w, 3, kCount, {0.0, 0.0}, zero, zero);
  EXPECT_TRUE(cdds::wait_for_acks(w, kMatchTimeout));
  std::this_thread::sleep_for(50ms);
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_EQ(error, "");
  EXPECT_TRUE(other_thread);
  EXPECT_EQ(calls.load(), calls_before);  // removed: the last sample stays in the reader
  ASSERT_EQ(relayed.size(), std::size_t(kCount));
  for (int k = 0; k < kCount; ++k) ASSERT_EQ(relayed[std::size_t(k)], k);
  EXPECT_EQ(r.take([](const wire::AgentSample&) {}), 1u);
}

// The writer profile for receive threads never waits: once its unacknowledged data pass the
// watermark (here a reader that refuses everything beyond 4 samples), a write fails at once with
// kTimeout and sends nothing; after the reader drains and acknowledges, writing goes on, and the
// reader sees every sample that was written, in order.
TEST(DdsLayer, ListenerWriterProfileFailsAtOnceInsteadOfBlocking) {
  const std::string xml = loopback_xml(unique_tag(), 64u << 10);
  Node a(1, xml), b(2, xml);
  cdds::Topic<wire::AgentSample> ta(a.participant, "no_wait"), tb(b.participant, "no_wait");
  cdds::Writer<wire::AgentSample> w(a.participant, ta, cdds::qos::sample_stream_lossless_writer());
  cdds::Reader<wire::AgentSample> r(b.participant, tb, cdds::qos::sample_stream_lossless(4));
  ASSERT_TRUE(cdds::wait_for_publication_matched(w, 1, kMatchTimeout));
  ASSERT_TRUE(cdds::wait_for_subscription_matched(r, 1, kMatchTimeout));

  const std::vector<double> big(500, 0.25);  // ~12 kB per sample
  std::int64_t written = 0;
  bool refused = false;
  const auto start = Clock::now();
  while (written < 200 && !refused) {
    const auto before = Clock::now();
    try {
      write_sample(w, 1, written, big, big, big);
      ++written;
    } catch (const cdds::Error& e) {
      ASSERT_EQ(e.code(), cdds::retcode::kTimeout) << e.what();
      refused = true;
    }
    EXPECT_LT(Clock::now() - before, 100ms) << "write " << written << " waited";
  }
  ASSERT_TRUE(refused) << written << " writes of 36 kB, none refused, in "
                       << std::chrono::duration<double>(Clock::now() - start).count() << " s";
  EXPECT_LT(written, 20);
  // Drain; the writer retransmits what the reader refused, then everything is acknowledged.
  std::vector<std::int64_t> steps;
  const auto deadline = Clock::now() + 10s;
  while (std::int64_t(steps.size()) < written && Clock::now() < deadline) {
    r.take([&](const wire::AgentSample& s) { steps.push_back(s.step); });
    std::this_thread::sleep_for(1ms);
  }
  ASSERT_TRUE(cdds::wait_for_acks(w, kMatchTimeout));
  write_sample(w, 1, written, big, big, big);  // room again
  const auto last = receive(b.participant, r, 1, 5s);
  ASSERT_EQ(last.size(), 1u);
  steps.push_back(last[0].step);
  ASSERT_EQ(std::int64_t(steps.size()), written + 1);
  for (std::int64_t k = 0; k <= written; ++k) ASSERT_EQ(steps[std::size_t(k)], k);
}

TEST(DdsLayer, KeySeparatesRobots) {
  const std::string xml = loopback_xml(unique_tag());
  const cdds::Qos qos = cdds::qos::control();  // KEEP_LAST(1) *per robot*
  SampleLink link(xml, qos);
  Node& b = link.b;
  auto& w = link.w;
  auto& r = link.r;
  ASSERT_TRUE(link.matched());

  const std::vector<double> z{0.0, 0.0};
  for (int k = 0; k < 5; ++k) {
    write_sample(w, 1, k, {1.0, double(k)}, z, z);
    write_sample(w, 2, k, {2.0, double(k)}, z, z);
  }
  ASSERT_TRUE(cdds::wait_for_acks(w, kMatchTimeout));
  std::this_thread::sleep_for(100ms);  // acked samples are in the reader cache; margin anyway

  // Without the key, robot 2's last write would have replaced robot 1's in a depth-1 history.
  std::map<std::int32_t, ReceivedSample> last;
  std::size_t n = 0;
  const auto got = receive(b.participant, r, 2, kMatchTimeout);
  for (const auto& s : got) {
    last[s.robot] = s;
    ++n;
  }
  EXPECT_EQ(n, 2u);
  ASSERT_EQ(last.size(), 2u);
  EXPECT_EQ(last[1].step, 4);
  EXPECT_EQ(last[1].q[0], 1.0);
  EXPECT_EQ(last[2].step, 4);
  EXPECT_EQ(last[2].q[0], 2.0);
  EXPECT_NE(last[1].instance, last[2].instance);
}

TEST(DdsLayer, DifferentTagDoesNotSeeData) {
  const std::string tag = unique_tag();
  const std::string xml = loopback_xml(tag);
  const std::string other_xml = loopback_xml(tag + "_other");
  Node a(1, xml), same(2, xml), other(3, other_xml);
  cdds::Topic<wire::AgentSample> ta(a.participant, wire::kAgentSampleTopic);
  cdds::Topic<wire::AgentSample> ts(same.participant, wire::kAgentSampleTopic);
  cdds::Topic<wire::AgentSample> to(other.participant, wire::kAgentSampleTopic);
  const cdds::Qos qos = cdds::qos::sample_stream_lossless(64);
  cdds::Writer<wire::AgentSample> w(a.participant, ta, qos);
  cdds::Reader<wire::AgentSample> r_same(same.participant, ts, qos);
  cdds::Reader<wire::AgentSample> r_other(other.participant, to, qos);

  // Positive control: the same-tag reader matches and receives.
  ASSERT_TRUE(cdds::wait_for_subscription_matched(r_same, 1, kMatchTimeout));
  ASSERT_TRUE(cdds::wait_for_publication_matched(w, 1, kMatchTimeout));
  const std::vector<double> z{0.0, 0.0};
  for (int k = 0; k < 5; ++k) write_sample(w, 1, k, z, z, z);
  ASSERT_TRUE(cdds::wait_for_acks(w, kMatchTimeout));
  EXPECT_EQ(receive(same.participant, r_same, 5, kMatchTimeout).size(), 5u);

  // The other tag never matches and gets nothing, although it has had as long as the control.
  EXPECT_FALSE(cdds::wait_for_subscription_matched(r_other, 1, 1s));
  EXPECT_EQ(cdds::subscription_matched(r_other).total_count, 0u);
  EXPECT_EQ(cdds::publication_matched(w).current_count, 1u);
  EXPECT_TRUE(receive(other.participant, r_other, 1, 300ms).empty());
}

TEST(DdsLayer, ControlProfileDeliversToLateJoinersWithStrings) {
  const std::string xml = loopback_xml(unique_tag());
  Node a(1, xml), b(2, xml);
  cdds::Topic<wire::Hello> ta(a.participant, wire::kHelloTopic);
  cdds::Topic<wire::Hello> tb(b.participant, wire::kHelloTopic);
  const cdds::Qos qos = cdds::qos::control();
  cdds::Writer<wire::Hello> w(a.participant, ta, qos);

  const std::string hash = "sha256:0123456789abcdef";
  for (bool ready : {false, true}) {  // KEEP_LAST(1): only the latest state per robot survives
    wire::Hello h{};
    h.robot = 4;
    h.protocol_version = wire::kProtocolVersion;
    h.run_id = 0xfeedbeefcafe1234ull;
    h.dof = 2;
    h.scenario_hash = wire::borrow(hash);
    h.ready = ready;
    w.write(h);
  }
  // Reader created after the writes: transient-local hands it the stored Hello.
  cdds::Reader<wire::Hello> r(b.participant, tb, qos);
  cdds::WaitSet ws(b.participant);
  cdds::ReadCondition rc(r);
  ws.attach(rc, 7);
  std::vector<std::intptr_t> triggered;
  std::vector<std::pair<std::string, bool>> got;
  const auto deadline = Clock::now() + kMatchTimeout;
  while (got.empty() && ws.wait_until(deadline, triggered)) {
    EXPECT_EQ(triggered, std::vector<std::intptr_t>{7});
    r.take([&](const wire::Hello& h) {
      EXPECT_EQ(h.robot, 4);
      EXPECT_EQ(h.run_id, 0xfeedbeefcafe1234ull);
      EXPECT_EQ(h.protocol_version, wire::kProtocolVersion);
      got.emplace_back(h.scenario_hash, h.ready);
    });
  }
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].first, hash);
  EXPECT_TRUE(got[0].second);
}

TEST(DdsLayer, ExceptionInTakeCallbackPropagates) {
  const std::string xml = loopback_xml(unique_tag());
  const cdds::Qos qos = cdds::qos::sample_stream_lossless(64);
  SampleLink link(xml, qos);
  Node& b = link.b;
  auto& w = link.w;
  auto& r = link.r;
  ASSERT_TRUE(link.matched());
  const std::vector<double> z{0.0, 0.0};
  for (int k = 0; k < 4; ++k) write_sample(w, 1, k, z, z, z);
  ASSERT_TRUE(cdds::wait_for_acks(w, kMatchTimeout));
  std::this_thread::sleep_for(100ms);

  // Take one at a time: the loan of the throwing call is returned and the reader stays usable.
  EXPECT_THROW(r.take([](const wire::AgentSample&) { throw std::runtime_error("boom"); }, 1),
               std::runtime_error);
  const auto rest = receive(b.participant, r, 3, kMatchTimeout);
  ASSERT_EQ(rest.size(), 3u);
  EXPECT_EQ(rest[0].step, 1);
  EXPECT_EQ(rest[2].step, 3);
}

// ---------------------------------------------------------------------------------------------
// Waiting and status

TEST(DdsLayer, WaitSetTimesOutCleanly) {
  const std::string xml = loopback_xml(unique_tag());
  Node a(1, xml);
  cdds::Topic<wire::Grant> t(a.participant, wire::kGrantTopic);
  cdds::Reader<wire::Grant> r(a.participant, t, cdds::qos::control());
  cdds::WaitSet ws(a.participant);
  cdds::ReadCondition rc(r);
  ws.attach(rc, 1);

  auto start = Clock::now();
  EXPECT_FALSE(ws.wait(300ms));
  auto elapsed = Clock::now() - start;
  EXPECT_GE(elapsed, 250ms);
  EXPECT_LT(elapsed, 2s);

  std::vector<std::intptr_t> triggered{99};
  start = Clock::now();
  EXPECT_FALSE(ws.wait_until(start + 200ms, triggered));
  EXPECT_TRUE(triggered.empty());
  EXPECT_LT(Clock::now() - start, 2s);
  EXPECT_FALSE(ws.wait(-5s));  // a deadline in the past polls once

  // A guard condition wakes the wait at once (shutdown path).
  cdds::GuardCondition gc(a.participant);
  ws.attach(gc, 2);
  std::thread waker([&] {
    std::this_thread::sleep_for(50ms);
    gc.set();
  });
  start = Clock::now();
  EXPECT_TRUE(ws.wait(5s, triggered));
  waker.join();
  EXPECT_LT(Clock::now() - start, 2s);
  EXPECT_EQ(triggered, std::vector<std::intptr_t>{2});
  EXPECT_TRUE(gc.take());
  EXPECT_FALSE(gc.take());
  ws.detach(gc);
  EXPECT_FALSE(ws.wait(10ms));
}

TEST(DdsLayer, LivelinessAndMatchDropWhenWriterGoes) {
  const std::string xml = loopback_xml(unique_tag());
  Node a(1, xml), b(2, xml);
  cdds::Topic<wire::Progress> ta(a.participant, wire::kProgressTopic);
  cdds::Topic<wire::Progress> tb(b.participant, wire::kProgressTopic);
  const cdds::Qos qos = cdds::qos::control(200ms);
  std::optional<cdds::Writer<wire::Progress>> w;
  w.emplace(a.participant, ta, qos);
  cdds::Reader<wire::Progress> r(b.participant, tb, qos);
  ASSERT_TRUE(cdds::wait_for_subscription_matched(r, 1, kMatchTimeout));

  const std::string msg;
  wire::Progress p{};
  p.robot = 2;
  p.completed_step = 10;
  p.status = wire::kProgressRunning;
  p.message = wire::borrow(msg);
  w->write(p);  // automatic liveliness: the writer is alive from its first write/match on
  ASSERT_TRUE(cdds::wait_for_acks(*w, kMatchTimeout));
  const auto deadline = Clock::now() + kMatchTimeout;
  while (cdds::liveliness_changed(r).alive_count < 1 && Clock::now() < deadline) {
    std::this_thread::sleep_for(5ms);
  }
  EXPECT_EQ(cdds::liveliness_changed(r).alive_count, 1u);
  EXPECT_EQ(cdds::requested_incompatible_qos(r).total_count, 0u);
  EXPECT_EQ(cdds::offered_incompatible_qos(*w).total_count, 0u);

  w.reset();  // clean delete: seen within milliseconds (a crash would take one lease)
  const auto deadline2 = Clock::now() + 3s;
  while (cdds::subscription_matched(r).current_count > 0 && Clock::now() < deadline2) {
    std::this_thread::sleep_for(5ms);
  }
  EXPECT_EQ(cdds::subscription_matched(r).current_count, 0u);
  EXPECT_EQ(cdds::liveliness_changed(r).alive_count, 0u);
}

TEST(DdsLayer, MoveTransfersOwnership) {
  const std::string xml = loopback_xml(unique_tag());
  Node a(1, xml);
  cdds::Topic<wire::Stop> t(a.participant, wire::kStopTopic);
  cdds::Writer<wire::Stop> w1(a.participant, t, cdds::qos::control());
  const cdds::Handle h = w1.handle();
  cdds::Writer<wire::Stop> w2(std::move(w1));
  EXPECT_FALSE(w1);
  EXPECT_EQ(w2.handle(), h);
  const std::string text = "horizon";
  wire::Stop s{};
  s.reason = wire::kStopHorizon;
  s.reason_text = wire::borrow(text);
  EXPECT_NO_THROW(w2.write(s));
  cdds::Qos q1 = cdds::qos::sample_stream_lossless(4);
  cdds::Qos q2 = q1;  // deep copy
  cdds::Qos q3 = std::move(q1);
  EXPECT_NE(q2.get(), q3.get());
  EXPECT_NE(q1.get(), nullptr);
}

// ---------------------------------------------------------------------------------------------
// Project rule: only idl/dds/src includes dds.h.

// Source files of the project outside `allowed` with a line matching `pattern`.
std::vector<std::string> sources_matching(const std::regex& pattern,
                                          const std::filesystem::path& allowed) {
  namespace fs = std::filesystem;
  const fs::path root = CONSENSUS_SOURCE_DIR;
  std::vector<std::string> offenders;
  for (const char* top : {"agent", "plant", "tools", "launch", "tests", "bench", "idl"}) {
    const fs::path dir = root / top;
    if (!fs::is_directory(dir)) continue;
    for (const auto& entry : fs::recursive_directory_iterator(dir)) {
      if (!entry.is_regular_file()) continue;
      const std::string ext = entry.path().extension().string();
      if (ext != ".hpp" && ext != ".cpp" && ext != ".h" && ext != ".c" && ext != ".cc") continue;
      const auto rel = entry.path().lexically_relative(root / allowed);
      if (!rel.empty() && rel.native().rfind("..", 0) != 0) continue;  // inside `allowed`
      std::ifstream in(entry.path());
      for (std::string line; std::getline(in, line);) {
        if (std::regex_search(line, pattern)) {
          offenders.push_back(entry.path().string());
          break;
        }
      }
    }
  }
  return offenders;
}

std::string listed(const std::vector<std::string>& files) {
  std::string list;
  for (const auto& f : files) list += "\n  " + f;
  return list;
}

TEST(DdsLayer, OnlyTheDdsLayerIncludesDdsH) {
  const std::regex include_dds(R"(^\s*#\s*include\s*[<"]dds/dds\.h[>"])");
  const auto offenders =
      sources_matching(include_dds, std::filesystem::path("idl") / "dds" / "src");
  EXPECT_TRUE(offenders.empty()) << "dds.h included outside idl/dds/src:" << listed(offenders);
}

// The generated C structs' sequences are read and written only by the layer (wire.hpp): the
// rest of the project decodes through wire::for_each_sample and wire::progress_q.
TEST(DdsLayer, OnlyTheDdsLayerTouchesSequenceFields) {
  const std::regex c_sequence(R"([.]_(buffer|length)\b)");
  const auto offenders = sources_matching(c_sequence, std::filesystem::path("idl") / "dds");
  EXPECT_TRUE(offenders.empty()) << "C sequence fields used outside idl/dds:" << listed(offenders);
}

// ---------------------------------------------------------------------------------------------
// Decoding a sample message

TEST(Wire, ForEachSampleYieldsEverySampleInOrder) {
  const std::vector<double> q{1, 2, 3, 4, 5, 6}, vhat{-1, -2, -3, -4, -5, -6},
      qdot_r{10, 20, 30, 40, 50, 60};
  const wire::AgentSample m =
      wire::make_agent_sample(42, 7, 100, 0.1, q.data(), vhat.data(), qdot_r.data(), 2, 3);
  std::vector<std::int64_t> steps;
  std::vector<double> seen_q, seen_vhat, seen_qdot_r;
  wire::for_each_sample(m, 2, [&](const wire::SampleView& s) {
    steps.push_back(s.step);
    seen_q.insert(seen_q.end(), s.q, s.q + 2);
    seen_vhat.insert(seen_vhat.end(), s.vhat, s.vhat + 2);
    seen_qdot_r.insert(seen_qdot_r.end(), s.qdot_r, s.qdot_r + 2);
  });
  EXPECT_EQ(steps, (std::vector<std::int64_t>{100, 101, 102}));
  EXPECT_EQ(seen_q, q);
  EXPECT_EQ(seen_vhat, vhat);
  EXPECT_EQ(seen_qdot_r, qdot_r);
}

TEST(Wire, ForEachSampleRejectsWrongLengthsByName) {
  const std::vector<double> six(6, 1.0), five(5, 1.0);
  auto expect_rejected = [](const wire::AgentSample& m, std::size_t dof, const std::string& what) {
    int calls = 0;
    try {
      wire::for_each_sample(m, dof, [&](const wire::SampleView&) { ++calls; });
      ADD_FAILURE() << "accepted a message that should name " << what;
    } catch (const wire::Malformed& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find("malformed sample message from robot 7 at step 100"),
                std::string::npos)
          << message;
      EXPECT_NE(message.find(what), std::string::npos) << message;
    }
    EXPECT_EQ(calls, 0) << "no sample of a malformed message may be delivered";
  };
  auto message = [&](const std::vector<double>& q, const std::vector<double>& vhat,
                     const std::vector<double>& qdot_r, std::int32_t count) {
    wire::AgentSample m =
        wire::make_agent_sample(42, 7, 100, 0.1, q.data(), vhat.data(), qdot_r.data(), 2, count);
    m.q = wire::borrow(q);
    m.vhat = wire::borrow(vhat);
    m.qdot_r = wire::borrow(qdot_r);
    return m;
  };
  expect_rejected(message(five, six, six, 3), 2, "q holds 5 values, not count 3 x dof 2 = 6");
  expect_rejected(message(six, five, six, 3), 2, "vhat holds 5 values");
  expect_rejected(message(six, six, five, 3), 2, "qdot_r holds 5 values");
  expect_rejected(message(six, six, six, 2), 2, "q holds 6 values, not count 2 x dof 2 = 4");
  expect_rejected(message(six, six, six, 3), 3, "dof 3 = 9");
  expect_rejected(message(six, six, six, 0), 2, "count 0");
  expect_rejected(message(six, six, six, -1), 2, "count -1");
  EXPECT_NO_THROW(wire::check_agent_sample(message(six, six, six, 3), 2));
  EXPECT_NO_THROW(wire::check_agent_sample(message(six, six, six, 1), 6));
}

// Trust on the wire: a count whose count x dof wraps in 32 bits (1431655766 x 3 = 2 mod 2^32) must
// not pass as two values; the length check multiplies in 64 bits.
TEST(Wire, CountTimesDofIsComputedIn64Bits) {
  const std::vector<double> two{1.0, 2.0};
  wire::AgentSample m =
      wire::make_agent_sample(42, 5, 10, 0.0, two.data(), two.data(), two.data(), 2, 1);
  m.count = 1431655766;
  try {
    wire::check_agent_sample(m, 3);
    ADD_FAILURE() << "accepted a wrapped count";
  } catch (const wire::Malformed& e) {
    EXPECT_NE(std::string(e.what()).find("q holds 2 values, not count 1431655766 x dof 3 = "
                                         "4294967298"),
              std::string::npos)
        << e.what();
  }
  int calls = 0;
  EXPECT_THROW(wire::for_each_sample(m, std::size_t(3), [&](const wire::SampleView&) { ++calls; }),
               wire::Malformed);
  EXPECT_EQ(calls, 0);
}

TEST(Wire, NonFiniteValuesAreRejectedByName) {
  std::vector<double> q(6, 0.5), vhat(6, 0.0), qdot_r(6, 0.0);
  q[4] = std::nan("");  // sample 2 of 3 (dof 2): step 1001
  const wire::AgentSample m =
      wire::make_agent_sample(42, 5, 999, 0.0, q.data(), vhat.data(), qdot_r.data(), 2, 3);
  try {
    wire::check_agent_sample(m, 2);
    ADD_FAILURE() << "accepted NaN";
  } catch (const wire::Malformed& e) {
    EXPECT_EQ(std::string(e.what()), "robot 5 sent NaN positions (q) at step 1001");
  }
  q[4] = 0.5;
  vhat[0] = -INFINITY;
  try {
    wire::check_agent_sample(m, 2);
    ADD_FAILURE() << "accepted -inf";
  } catch (const wire::Malformed& e) {
    EXPECT_EQ(std::string(e.what()), "robot 5 sent infinite velocity estimates (vhat) at step 999");
  }
  vhat[0] = 0.0;
  EXPECT_NO_THROW(wire::check_agent_sample(m, 2));
}

// The stream of one writer is reliable and in order: each message starts where the last ended.
TEST(Wire, SampleExpectationChecksEveryField) {
  const std::vector<double> v(4, 0.25);
  const wire::SampleExpectation e{42, 5, 2, 100, 1000};
  auto message = [&](std::int64_t step) {
    return wire::make_agent_sample(42, 5, step, 0.0, v.data(), v.data(), v.data(), 2, 2);
  };
  auto rejected = [&](const wire::AgentSample& m, const std::string& what) {
    try {
      wire::check_agent_sample(m, e);
      ADD_FAILURE() << "accepted; expected " << what;
    } catch (const wire::Malformed& error) {
      EXPECT_NE(std::string(error.what()).find(what), std::string::npos) << error.what();
    }
  };
  EXPECT_NO_THROW(wire::check_agent_sample(message(100), e));
  rejected(message(99), "the stream is at step 100 (a repeated or forged sample)");
  rejected(message(101), "the stream is at step 100 (samples missing, or forged ahead)");
  rejected(message(0), "a repeated or forged sample");
  wire::AgentSample m = message(100);
  m.run_id = 43;
  rejected(m, "run id 43, this run is 42");
  m = message(100);
  m.robot = 6;
  rejected(m, "on the stream of robot 5");
  m = message(100);
  m.protocol_version = wire::kProtocolVersion + 1;
  rejected(m, "robot 5 speaks protocol");
  const wire::SampleExpectation at_end{42, 5, 2, 1000, 1000};
  try {
    wire::check_agent_sample(message(1000), at_end);
    ADD_FAILURE() << "accepted samples beyond the horizon";
  } catch (const wire::Malformed& error) {
    EXPECT_NE(std::string(error.what()).find("beyond the horizon 1000"), std::string::npos);
  }
}

// Found by fuzz_agent_sample: a forged step near 2^63 whose expectation matches must be refused
// by its range, not by arithmetic that overflows (step + count), and a NaN at such a step must
// name it without overflowing either.
TEST(Wire, StepsNearTheLimitAreRefusedWithoutOverflow) {
  const std::vector<double> v(4, 0.25);
  const std::int64_t huge = std::numeric_limits<std::int64_t>::max();
  const wire::AgentSample m =
      wire::make_agent_sample(42, 5, huge, 0.0, v.data(), v.data(), v.data(), 2, 2);
  try {
    wire::check_agent_sample(m, wire::SampleExpectation{42, 5, 2, huge, 1000});
    ADD_FAILURE() << "accepted a step beyond the horizon";
  } catch (const wire::Malformed& e) {
    EXPECT_NE(std::string(e.what()).find("outside the run's steps 0..1000"), std::string::npos)
        << e.what();
  }
  std::vector<double> q(4, 0.25);
  q[3] = std::nan("");
  const wire::AgentSample bad =
      wire::make_agent_sample(42, 5, huge, 0.0, q.data(), v.data(), v.data(), 2, 2);
  try {
    wire::check_agent_sample(bad, 2);
    ADD_FAILURE() << "accepted NaN";
  } catch (const wire::Malformed& e) {
    EXPECT_EQ(std::string(e.what()),
              "robot 5 sent NaN positions (q) at step " + std::to_string(huge) + " + 1");
  }
}

TEST(Wire, ControlMessagesAreValidated) {
  wire::Grant g{42, 500, 0};
  EXPECT_NO_THROW(wire::check_grant(g, 42, 1000));
  g.until_step = 1001;
  EXPECT_THROW(wire::check_grant(g, 42, 1000), wire::Malformed);
  g.until_step = -1;
  EXPECT_THROW(wire::check_grant(g, 42, 1000), wire::Malformed);
  EXPECT_THROW(wire::check_grant(wire::Grant{41, 5, 0}, 42, 1000), wire::Malformed);

  const std::string text = "why";
  wire::Stop stop{42, wire::kStopFailure, wire::borrow(text)};
  EXPECT_NO_THROW(wire::check_stop(stop, 42));
  stop.reason = 7;
  EXPECT_THROW(wire::check_stop(stop, 42), wire::Malformed);

  std::vector<double> q{0.1, 0.2};
  wire::Progress p{};
  p.robot = 5;
  p.run_id = 42;
  p.completed_step = 10;
  p.status = wire::kProgressRunning;
  p.message = wire::borrow(text);
  p.q = wire::borrow(q);
  EXPECT_NO_THROW(wire::check_progress(p, 42, 2, 1000));
  EXPECT_THROW(wire::check_progress(p, 42, 3, 1000), wire::Malformed);
  p.status = 9;
  EXPECT_THROW(wire::check_progress(p, 42, 2, 1000), wire::Malformed);
  p.status = wire::kProgressDone;
  p.completed_step = 5000;
  EXPECT_THROW(wire::check_progress(p, 42, 2, 1000), wire::Malformed);
  p.completed_step = 10;
  q[1] = std::nan("");
  EXPECT_THROW(wire::check_progress(p, 42, 2, 1000), wire::Malformed);

  const std::string hash = "abc";
  wire::Hello h{5, wire::kProtocolVersion, 42, 2, wire::borrow(hash), true};
  EXPECT_NO_THROW(wire::check_hello(h, 42, 2));
  EXPECT_THROW(wire::check_hello(h, 42, 3), wire::Malformed);
  h.protocol_version = 99;
  EXPECT_THROW(wire::check_hello(h, 42, 2), wire::Malformed);
}

// Peer text is printed as data: quoted, with every control character escaped.
TEST(Wire, QuotedEscapesControlCharacters) {
  EXPECT_EQ(wire::quoted("plain"), "\"plain\"");
  EXPECT_EQ(wire::quoted("a\nconsensus-clock: run complete"),
            "\"a\\nconsensus-clock: run complete\"");
  EXPECT_EQ(wire::quoted("tab\there \"q\" back\\slash \x1b[31m"),
            "\"tab\\there \\\"q\\\" back\\\\slash \\x1b[31m\"");
  EXPECT_EQ(wire::quoted("\xff"), "\"\\xff\"");
  EXPECT_EQ(wire::quoted(nullptr), "(none)");
  EXPECT_EQ(wire::quoted("abcdef", 3), "\"abc\"...");
}

// Authenticity without security: the first writer matched is the genuine one; a second writer
// on the topic, or a sample from it, is an intruder, named by GUID and process.
TEST(DdsLayer, SoleWriterPinsTheFirstWriterAndNamesASecond) {
  const std::string xml = loopback_xml(unique_tag());
  const cdds::Qos qos = cdds::qos::sample_stream_lossless(64);
  SampleLink link(xml, qos);
  ASSERT_TRUE(link.matched());
  const cdds::PeerDirectory peers(link.b.participant);
  cdds::SoleWriter sole("robot 5", peers);
  EXPECT_TRUE(sole.check(link.r));
  const std::uint64_t genuine = sole.pinned_handle();
  EXPECT_NE(genuine, 0u);
  write_sample(link.w, 5, 0, {1.0}, {0.0}, {0.0});
  std::vector<std::uint64_t> senders;
  const auto deadline = Clock::now() + kMatchTimeout;
  while (senders.empty() && Clock::now() < deadline) {
    link.r.take([&](const wire::AgentSample&, const cdds::SampleInfo& info) {
      EXPECT_NO_THROW(sole.check(link.r, info));
      senders.push_back(info.publication_handle);
    });
    std::this_thread::sleep_for(2ms);
  }
  ASSERT_EQ(senders, std::vector<std::uint64_t>{genuine});

  Node intruder(3, xml);
  cdds::Topic<wire::AgentSample> topic(intruder.participant, wire::kAgentSampleTopic);
  cdds::Writer<wire::AgentSample> second(intruder.participant, topic, qos);
  ASSERT_TRUE(cdds::wait_for_subscription_matched(link.r, 2, kMatchTimeout));
  try {
    sole.check(link.r);
    ADD_FAILURE() << "a second writer was accepted";
  } catch (const cdds::Intruder& e) {
    const std::string text = e.what();
    EXPECT_EQ(text.rfind("another process is publishing as robot 5: writer ", 0), 0u) << text;
    EXPECT_NE(text.find("pid " + std::to_string(::getpid())), std::string::npos) << text;
    EXPECT_NE(text.find("matched at discovery"), std::string::npos) << text;
  }
  EXPECT_EQ(sole.pinned_handle(), genuine);
}

// The reported crash, end to end: a message with count 1431655766 and two values, and one with
// NaN positions, cross Cyclone intact and are refused by the decode step of a 3-DOF receiver
// (inside the reader's take, as in the agent's listener) instead of read beyond the buffer.
TEST(DdsLayer, HugeCountAndNaNOverTheWireAreRefusedByName) {
  const std::string xml = loopback_xml(unique_tag());
  const cdds::Qos qos = cdds::qos::sample_stream_lossless(64);
  SampleLink link(xml, qos);
  ASSERT_TRUE(link.matched());
  const std::vector<double> two{1.0, 2.0}, three{0.1, std::nan(""), 0.3}, zero(3, 0.0);
  wire::AgentSample huge =
      wire::make_agent_sample(42, 5, 0, 0.0, two.data(), two.data(), two.data(), 2, 1);
  huge.count = 1431655766;
  link.w.write(huge);
  link.w.write(
      wire::make_agent_sample(42, 5, 0, 0.0, three.data(), zero.data(), zero.data(), 3, 1));
  std::vector<std::string> refused;
  int delivered = 0;
  const wire::SampleExpectation expected{42, 5, 3, 0, 1000};
  const auto deadline = Clock::now() + kMatchTimeout;
  while (refused.size() < 2 && Clock::now() < deadline) {
    link.r.take([&](const wire::AgentSample& m) {
      try {
        wire::for_each_sample(m, expected, [&](const wire::SampleView&) { ++delivered; });
      } catch (const wire::Malformed& e) {
        refused.push_back(e.what());
      }
    });
    std::this_thread::sleep_for(2ms);
  }
  ASSERT_EQ(refused.size(), 2u);
  EXPECT_NE(refused[0].find("q holds 2 values, not count 1431655766 x dof 3"), std::string::npos)
      << refused[0];
  EXPECT_EQ(refused[1], "robot 5 sent NaN positions (q) at step 0");
  EXPECT_EQ(delivered, 0);
}

// One participant per robot, writing in that robot's partition: a second participant speaking
// for the same robot, or a writer claiming a robot outside its partition, is named.
TEST(DdsLayer, ParticipantPinsRefuseASecondParticipantForARobot) {
  const std::string xml = loopback_xml(unique_tag());
  Node clock(1, xml), agent(2, xml), intruder(3, xml);
  const cdds::Qos qos = cdds::qos::control();
  auto in = [&](int robot) {
    return cdds::qos::in_partitions(qos, {wire::robot_partition(robot)});
  };
  cdds::Topic<wire::Progress> tc(clock.participant, wire::kProgressTopic),
      ta(agent.participant, wire::kProgressTopic), ti(intruder.participant, wire::kProgressTopic);
  cdds::Reader<wire::Progress> r(
      clock.participant, tc,
      cdds::qos::in_partitions(qos, {wire::robot_partition(5), wire::robot_partition(6)}));
  cdds::Writer<wire::Progress> genuine(agent.participant, ta, in(5)),
      own(intruder.participant, ti, in(6)), fake(intruder.participant, ti, in(5));
  ASSERT_TRUE(cdds::wait_for_subscription_matched(r, 3, kMatchTimeout));
  const cdds::PeerDirectory peers(clock.participant);
  cdds::ParticipantPins pins(peers);
  const std::string empty;
  wire::Progress p{};
  p.robot = 5;
  p.run_id = 42;
  p.message = wire::borrow(empty);
  genuine.write(p);
  int seen = 0;
  auto drain = [&](int want) {
    const auto deadline = Clock::now() + kMatchTimeout;
    while (seen < want && Clock::now() < deadline) {
      r.take([&](const wire::Progress& m, const cdds::SampleInfo& info) {
        ++seen;
        pins.check(r, info, m.robot);
      });
      std::this_thread::sleep_for(2ms);
    }
  };
  EXPECT_NO_THROW(drain(1));
  ASSERT_EQ(seen, 1);
  p.robot = 6;  // another robot from the intruder, in its partition, is its own business here
  own.write(p);
  EXPECT_NO_THROW(drain(2));
  p.robot = 5;  // robot 5 claimed from robot 6's partition
  own.write(p);
  try {
    drain(3);
    ADD_FAILURE() << "a claim of robot 5 from robot 6's partition was accepted";
  } catch (const cdds::Intruder& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("another process is publishing as robot 5: writer ", 0), 0u) << what;
    EXPECT_NE(what.find("writes in partition(s) 'robot_6', not 'robot_5'"), std::string::npos)
        << what;
  }
  fake.write(p);  // robot 5 claimed in its partition by a second participant
  try {
    drain(4);
    ADD_FAILURE() << "a second participant for robot 5 was accepted";
  } catch (const cdds::Intruder& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("another process is publishing as robot 5: writer ", 0), 0u) << what;
    EXPECT_NE(what.find("that spoke for it first"), std::string::npos) << what;
  }
}

TEST(Wire, ProgressQCopiesThePositions) {
  const std::vector<double> q{0.5, -0.25};
  wire::Progress p{};
  p.q = wire::borrow(q);
  EXPECT_EQ(wire::progress_q(p), q);
  p.q = wire::borrow(nullptr, 0);
  EXPECT_TRUE(wire::progress_q(p).empty());
}

}  // namespace
