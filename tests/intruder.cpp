// consensus-intruder: a hostile local program built from the project's IDL, for
// tests/test_distributed_intruder.sh (docs/architecture.md, "Trust on the wire"). It joins a
// running distributed run with the run's own DDS config (the Tag there gives the run id, the domain
// is on every process's command line) and plays one attack. The victim's samples are those of its
// edge --robot ID -> --to ID (one sample topic per directed edge):
//   sample-next      a forged AgentSample of the victim robot at its next step, q + 0.001
//   sample-zero      a forged step 0 of the victim, as soon as it matches (before the first grant)
//   huge-count       count = 1431655766 with two values (count x 3 wraps to 2 in 32 bits)
//   nan              a NaN sample of the victim at its next step
//   stop             a Stop(FAILURE) as if from the clock
//   progress-failed  a Progress(FAILED) of the victim with a newline in its message
//   second-writer    a second writer on the victim's sample topic and a Hello claiming it
//   old-hello        a Hello of the victim in protocol kProtocolVersion - 1, as an agent built
//                    before the last protocol change would send it, and nothing else
//   pre-partition-hello  a Hello of the victim in protocol 3 in the default partition, as an
//                    agent built before Hello moved into the robot's partition sent it
//   secure-read      against a secure run: listen on the victim's sample topic and on Hello and
//                    Progress for --linger seconds; prints what it received and matched.
//   secure-write     against a secure run: write forged samples of the victim for --linger
//                    seconds; prints how many readers it matched. (Read and write are separate
//                    processes: in one, the reader would match the intruder's own writer.)
//   secure-claim     Hello and Progress claiming the victim, written in the victim's partition
//                    for --linger seconds; prints how many readers they matched (a secure run's
//                    access control refuses them to anyone but the victim; a plain run's clock
//                    names the second participant and fails the run).
//                    With --security DIR --as NAME the intruder joins with that identity
//                    (another CA's, or robot 3's own), without, as an unauthenticated one.
// It uses only the project's DDS layer (no dds.h). Exit status 0 once the attack was sent
// (and kept up for --linger seconds), 2 on bad usage, 1 if it could not reach the run.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iostream>
#include <limits>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "consensus/dds/dds.hpp"
#include "consensus/session/session.hpp"

namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
namespace dds = consensus::dds;
namespace wire = consensus::dds::wire;
using consensus::run::Connection;
using consensus::session::Session;

int usage() {
  std::cerr << "usage: consensus-intruder --dds-config FILE --domain N --attack ATTACK "
               "[--robot ID --to ID] [--linger S] [--security DIR --as NAME]\n";
  return 2;
}

/// Every step of a secure probe that DDS Security may refuse is tried and reported; the last
/// line "intruder: secure-read: received R samples, wrote W, matched M" is what the test reads.
/// M counts the matches its readers or writers ever had (the largest DDS total_count among
/// them), not those current at some instant: against a plain run, the clock fails the run as
/// soon as a claim arrives, and the claim's match lasts only until the run's readers are gone
/// (10 ms at times here), shorter than a poll of it under load may be apart.
int secure_probe(const Connection& connection, std::uint64_t run_id, int victim, int receiver,
                 double linger, const std::string& attack) {
  const bool write = attack == "secure-write", claim = attack == "secure-claim";
  const auto say = [&](const std::string& what) {
    std::cout << "intruder: " << attack << ": " << what << std::endl;
  };
  std::optional<Session> session;
  try {
    session.emplace(connection, run_id);
  } catch (const std::exception& e) {
    say(std::string("refused: participant: ") + e.what());
    say("received 0 samples, wrote 0, matched 0");
    return 0;
  }
  const dds::Qos control = dds::qos::control();
  const dds::Qos sample_reader_qos = dds::qos::sample_stream_lossless(1000);
  std::optional<dds::Topic<wire::AgentSample>> topic;
  std::optional<dds::Reader<wire::AgentSample>> samples;
  std::optional<dds::Reader<wire::Hello>> hellos;
  std::optional<dds::Reader<wire::Progress>> progress;
  std::optional<dds::Writer<wire::AgentSample>> writer;
  std::optional<dds::Writer<wire::Hello>> hello_claim;
  std::optional<dds::Writer<wire::Progress>> progress_claim;
  auto attempt = [&](const std::string& what, auto&& make) {
    try {
      make();
      say("created " + what);
    } catch (const std::exception& e) {
      say("refused: " + what + ": " + e.what());
    }
  };
  const std::string whose = "robot " + std::to_string(victim) + "'s";
  const std::string edge = std::to_string(victim) + " -> " + std::to_string(receiver);
  if (!claim)
    attempt("the sample topic of edge " + edge, [&] {
      topic.emplace(session->participant, dds::wire::sample_topic_name(victim, receiver));
    });
  if (claim) {
    const dds::Qos in_victims = Session::robot_control_writer_qos(victim);
    attempt("a Hello writer in " + whose + " partition",
            [&] { hello_claim.emplace(session->participant, session->hello, in_victims); });
    attempt("a Progress writer in " + whose + " partition",
            [&] { progress_claim.emplace(session->participant, session->progress, in_victims); });
  }
  if (topic) {
    if (!write)
      attempt("a reader of robot " + std::to_string(victim) + "'s samples (edge " + edge + ")",
              [&] { samples.emplace(session->participant, *topic, sample_reader_qos); });
    else
      attempt(
          "a writer of robot " + std::to_string(victim) + "'s samples (edge " + edge + ")", [&] {
            writer.emplace(session->participant, *topic, dds::qos::sample_stream_lossless_writer());
          });
  }
  if (!write && !claim) {
    const dds::Qos in_victims = Session::robots_control_reader_qos({victim});
    attempt("a Hello reader",
            [&] { hellos.emplace(session->participant, session->hello, in_victims); });
    attempt("a Progress reader",
            [&] { progress.emplace(session->participant, session->progress, in_victims); });
  }
  std::size_t received = 0, written = 0;
  const std::vector<double> forged(6, 0.5);
  const std::string hash = "0", text = "intruder: a claim of robot " + std::to_string(victim);
  const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(linger));
  for (std::int64_t k = 1; Clock::now() < until; ++k) {
    if (samples) received += samples->take([](const wire::AgentSample&) {});
    if (hellos) received += hellos->take([](const wire::Hello&) {});
    if (progress) received += progress->take([](const wire::Progress&) {});
    if (writer) {
      try {
        writer->write(wire::make_agent_sample(run_id, victim, k, 0.0, forged.data(), forged.data(),
                                              forged.data(), 2, 1));
        ++written;
      } catch (const std::exception&) {
        // a full history: nobody acknowledges, which is the point
      }
    }
    if (hello_claim) {
      wire::Hello h{};
      h.robot = victim;
      h.protocol_version = wire::kProtocolVersion;
      h.run_id = run_id;
      h.dof = 2;
      h.scenario_hash = wire::borrow(hash);
      h.ready = true;
      hello_claim->write(h);
      ++written;
    }
    if (progress_claim) {
      progress_claim->write(consensus::session::make_progress(
          run_id, victim, k, wire::kProgressFailed, text, std::vector<double>(2, 0.5)));
      ++written;
    }
    std::this_thread::sleep_for(10ms);
  }
  std::uint32_t matched = 0;
  if (samples) matched = std::max(matched, dds::subscription_matched(*samples).total_count);
  if (hellos) matched = std::max(matched, dds::subscription_matched(*hellos).total_count);
  if (progress) matched = std::max(matched, dds::subscription_matched(*progress).total_count);
  if (writer) matched = std::max(matched, dds::publication_matched(*writer).total_count);
  if (hello_claim) matched = std::max(matched, dds::publication_matched(*hello_claim).total_count);
  if (progress_claim)
    matched = std::max(matched, dds::publication_matched(*progress_claim).total_count);
  say("received " + std::to_string(received) + " samples, wrote " + std::to_string(written) +
      ", matched " + std::to_string(matched));
  return 0;
}

// The run id from the config's discovery Tag "consensus-<16 hex digits>".
std::uint64_t run_id_from(const std::string& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  std::smatch m;
  const std::string xml = text.str();
  if (!std::regex_search(xml, m, std::regex("<Tag>consensus-([0-9a-f]{16})</Tag>")))
    throw std::runtime_error("no consensus Tag in " + file);
  return std::stoull(m[1].str(), nullptr, 16);
}

template <class Pred>
bool wait_until(Pred done, std::chrono::milliseconds limit) {
  const auto deadline = Clock::now() + limit;
  while (!done()) {
    if (Clock::now() > deadline) return false;
    std::this_thread::sleep_for(2ms);
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config, attack;
  std::uint32_t domain = 0;
  int victim = 5, receiver = 0;
  double linger = 3.0;
  Connection connection;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i], value = argv[i + 1];
    if (key == "--dds-config")
      config = value;
    else if (key == "--domain")
      domain = std::uint32_t(std::stoul(value));
    else if (key == "--attack")
      attack = value;
    else if (key == "--robot")
      victim = std::stoi(value);
    else if (key == "--to")
      receiver = std::stoi(value);
    else if (key == "--linger")
      linger = std::stod(value);
    else if (key == "--security")
      connection.security_dir = value;
    else if (key == "--as")
      connection.security_participant = value;
    else
      return usage();
  }
  if (config.empty() || attack.empty()) return usage();
  const bool on_samples = attack != "stop" && attack != "progress-failed" &&
                          attack != "secure-claim" && attack != "old-hello" &&
                          attack != "pre-partition-hello";
  if (on_samples && receiver == 0) {
    std::cerr << "intruder: " << attack << " needs --to: the receiver of the victim's edge\n";
    return usage();
  }
  try {
    const std::uint64_t run_id = run_id_from(config);
    connection.dds_config_file = config;
    connection.domain_id = domain;
    connection.run_id = run_id;
    if (attack == "secure-read" || attack == "secure-write" || attack == "secure-claim")
      return secure_probe(connection, run_id, victim, receiver, linger, attack);
    Session session(connection, run_id);
    const dds::Qos control = dds::qos::control();
    const auto say = [&](const std::string& what) {
      std::cout << "intruder: " << attack << ": " << what << std::endl;
    };

    // What any participant of the run can learn: the victim's dof (its Hello) and step (its
    // progress reports).
    // In the victim's partition, where its Hello and Progress are written (and where the
    // clock reads them).
    const dds::Qos victims_reader = Session::robots_control_reader_qos({victim});
    const dds::Qos victims_writer = Session::robot_control_writer_qos(victim);
    dds::Reader<wire::Hello> hellos(session.participant, session.hello, victims_reader);
    // Before any Hello of the victim: the clock pins this one. Protocol 4 put Hello into the
    // robot's partition; an agent before it said Hello in protocol 3, in the default partition.
    if (attack == "old-hello" || attack == "pre-partition-hello") {
      const bool in_partition = attack == "old-hello";
      dds::Writer<wire::Hello> hello(session.participant, session.hello,
                                     in_partition ? victims_writer : control);
      // In the partition this program's own reader matches too.
      if (!dds::wait_for_publication_matched(hello, in_partition ? 2 : 1, 10s))
        throw std::runtime_error("the clock's Hello reader did not match");
      const std::string hash = "0";
      wire::Hello h{};
      h.robot = victim;
      h.protocol_version = in_partition ? wire::kProtocolVersion - 1 : 3;
      h.run_id = run_id;
      h.dof = 2;
      h.scenario_hash = wire::borrow(hash);
      h.ready = false;
      // Volatile, like the Progress attack below: sent again while the clock reacts.
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(linger);
      do {
        hello.write(h);
        std::this_thread::sleep_for(50ms);
      } while (std::chrono::steady_clock::now() < until);
      say("sent a Hello of robot " + std::to_string(victim) + " in protocol " +
          std::to_string(h.protocol_version) +
          (in_partition ? " in its partition" : " in the default partition"));
      return 0;
    }
    dds::Reader<wire::Progress> progress(session.participant, session.progress, victims_reader);
    std::size_t dof = 0;
    std::int64_t step = -1;
    std::vector<double> q;
    auto learn = [&] {
      hellos.take([&](const wire::Hello& h) {
        if (h.robot == victim && h.dof > 0) dof = std::size_t(h.dof);
      });
      progress.take([&](const wire::Progress& p) {
        if (p.robot != victim) return;
        step = std::max<std::int64_t>(step, p.completed_step);
        if (!wire::progress_q(p).empty()) q = wire::progress_q(p);
      });
    };
    if (!wait_until(
            [&] {
              learn();
              return dof > 0;
            },
            20000ms))
      throw std::runtime_error("no Hello of robot " + std::to_string(victim));
    say("robot " + std::to_string(victim) + " has " + std::to_string(dof) + " joints");

    const dds::Topic<wire::AgentSample> topic(session.participant,
                                              dds::wire::sample_topic_name(victim, receiver));
    const dds::Qos sample_qos = dds::qos::sample_stream_lossless_writer();
    std::vector<dds::Writer<wire::AgentSample>> writers;
    writers.reserve(4);  // sample_writer() hands out references
    auto sample_writer = [&]() -> dds::Writer<wire::AgentSample>& {
      writers.emplace_back(session.participant, topic, sample_qos);
      if (!dds::wait_for_publication_matched(writers.back(), 1, 10s))
        throw std::runtime_error("no reader of robot " + std::to_string(victim) +
                                 "'s samples to robot " + std::to_string(receiver));
      return writers.back();
    };
    auto next_step = [&] {
      if (!wait_until(
              [&] {
                learn();
                return step > 0 && q.size() == dof;
              },
              20000ms))
        throw std::runtime_error("robot " + std::to_string(victim) + " reports no progress");
      return step + 1;
    };
    auto forge = [&](dds::Writer<wire::AgentSample>& w, std::int64_t k, double value_offset,
                     bool nan, std::int32_t count_override) {
      std::vector<double> fq = q.size() == dof ? q : std::vector<double>(dof, 0.0);
      for (double& v : fq) v = nan ? std::numeric_limits<double>::quiet_NaN() : v + value_offset;
      const std::vector<double> zero(dof, 0.0);
      wire::AgentSample m = wire::make_agent_sample(run_id, victim, k, 0.0, fq.data(), zero.data(),
                                                    zero.data(), dof, 1);
      if (count_override > 0) {  // two values, and a count whose count x dof wraps in 32 bits
        m.count = count_override;
        m.q = wire::borrow(fq.data(), 2);
        m.vhat = wire::borrow(zero.data(), 2);
        m.qdot_r = wire::borrow(zero.data(), 2);
      }
      w.write(m);
      say("sent a forged sample of robot " + std::to_string(victim) + " at step " +
          std::to_string(k) + " (count " + std::to_string(m.count) + ")");
    };

    if (attack == "sample-zero") {
      forge(sample_writer(), 0, 0.001, false, 0);
    } else if (attack == "sample-next") {
      auto& w = sample_writer();
      forge(w, next_step(), 0.001, false, 0);
    } else if (attack == "huge-count") {
      auto& w = sample_writer();
      forge(w, next_step(), 0.0, false, 1431655766);
    } else if (attack == "nan") {
      auto& w = sample_writer();
      forge(w, next_step(), 0.0, true, 0);
    } else if (attack == "second-writer") {
      sample_writer();
      dds::Writer<wire::Hello> hello(session.participant, session.hello, victims_writer);
      const std::string hash = "0";
      wire::Hello h{};
      h.robot = victim;
      h.protocol_version = wire::kProtocolVersion;
      h.run_id = run_id;
      h.dof = std::int32_t(dof);
      h.scenario_hash = wire::borrow(hash);
      h.ready = true;
      hello.write(h);
      say("a second writer on robot " + std::to_string(victim) + "'s samples, and its Hello");
      std::this_thread::sleep_for(std::chrono::duration<double>(linger));
    } else if (attack == "stop") {
      dds::Writer<wire::Stop> stop(session.participant, session.stop, control);
      dds::wait_for_publication_matched(stop, 1, 10s);
      const std::string text = "intruder: everything is fine, stop now";
      wire::Stop s{};
      s.run_id = run_id;
      s.reason = wire::kStopFailure;
      s.reason_text = wire::borrow(text);
      stop.write(s);
      say("sent a fake Stop");
    } else if (attack == "progress-failed") {
      next_step();
      dds::Writer<wire::Progress> writer(session.participant, session.progress, victims_writer);
      // Two readers: this program's own (it matches at once) and the clock's. Writing after
      // the first only would send the report before the clock can hear it (volatile data).
      if (!dds::wait_for_publication_matched(writer, 2, 10s))
        throw std::runtime_error("the clock's progress reader did not match");
      const std::string text = "fake failure\nconsensus-clock: run complete: forged line";
      // Progress is volatile, and the clock's reader may match this writer a little after this
      // writer matched it: a report sent in between reaches nobody. So, like an attacker who
      // means it, the report is sent again every 50 ms while the run reacts.
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(linger);
      int sent = 0;
      do {
        writer.write(consensus::session::make_progress(run_id, victim, step, wire::kProgressFailed,
                                                       text, q));
        ++sent;
        std::this_thread::sleep_for(50ms);
      } while (std::chrono::steady_clock::now() < until);
      say("sent a fake Progress(FAILED) of robot " + std::to_string(victim) + " " +
          std::to_string(sent) + " times");
      return 0;
    } else {
      return usage();
    }
    // Keep the writers (and what they wrote) alive while the run reacts.
    std::this_thread::sleep_for(std::chrono::duration<double>(linger));
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "intruder: " << attack << ": " << e.what() << std::endl;
    return 1;
  }
}
