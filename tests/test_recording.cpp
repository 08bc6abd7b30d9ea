// The recording library below its users (docs/recording.md): the recorder's own thread writes
// the file a recorder called directly writes, byte for byte, and fails as it would; the
// launcher's reader of its own files gets their metadata and events back, also from a file cut
// short; each /edge schema says which of the two kinds of edge message its file holds.
#include <gtest/gtest.h>
#include <unistd.h>

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "consensus/recording/mcap_reader.hpp"
#include "consensus/recording/recorder_thread.hpp"
#include "consensus/recording/run_recorder.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus {
namespace {

namespace fs = std::filesystem;
using recording::LogLevel;
using recording::RecorderThread;
using recording::RunInfo;
using recording::RunRecorder;
using scenario::load_scenario_string;
using scenario::Scenario;

const char* kRing =
    "name: ring\n"
    "time: {step: 0.001, horizon: 0.5}\n"
    "controller: {alpha: 2.0, K: 15.0, Gamma: 0.01, lambda1: 4.0, lambda2: 200.0}\n"
    "retraction: {enabled: false}\n"
    "robots:\n"
    "  - {id: 1, links: [{mass: 1.0, length: 1.0}, {mass: 0.8, length: 0.8}], q0: [0.9, -0.5], "
    "ahat0: [1.0, 0.25, 0.15]}\n"
    "  - {id: 2, links: [{mass: 1.2, length: 0.9}, {mass: 1.0, length: 0.7}], q0: [-0.6, 0.9], "
    "ahat0: [1.0, 0.25, 0.15]}\n"
    "  - {id: 3, links: [{mass: 1.5, length: 1.1}, {mass: 0.9, length: 0.9}], q0: [0.3, 1.4], "
    "ahat0: [1.0, 0.25, 0.15]}\n"
    "graph:\n"
    "  delay: 0.002\n"
    "  edges: [\"1 -> 2\", \"2 -> 3\", \"3 -> 1\"]\n";

class Recording : public ::testing::Test {
 protected:
  void SetUp() override {
    // A folder of our own (mkdtemp), so that TearDown removes only what this test made.
    std::string pattern = (fs::temp_directory_path() / "consensus-test-recording-XXXXXX").string();
    if (!::mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed");
    dir_ = pattern;
  }
  void TearDown() override { fs::remove_all(dir_); }
  static std::string bytes_of(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  /// Robot `id`'s CSV row at step k as RobotCsvWriter writes it: t, q, qdot, vhat, tau (two
  /// joints each) and ahat (three), each the shortest text of its double.
  static std::string row(int id, int k) {
    std::string text;
    char buffer[32];
    for (int c = 0; c < 12; ++c) {
      const double value = c == 0 ? k * 0.001 : std::sin(0.37 * k + c) * (id + 0.1 * c);
      if (c) text += ',';
      text.append(buffer, std::to_chars(buffer, buffer + sizeof buffer, value).ptr);
    }
    return text;
  }
  fs::path dir_;
};

RunInfo info() {
  RunInfo i;
  i.writer = "test_recording";
  i.command_line = "test_recording";
  i.hosts = {"localhost"};
  i.constant_edge_delays = false;
  return i;
}

TEST_F(Recording, ItsThreadWritesTheFileADirectRecorderWrites) {
  const Scenario s = load_scenario_string(kRing);
  const fs::path direct = dir_ / "direct.mcap", threaded = dir_ / "threaded.mcap";
  recording::McapOptions small;
  small.chunk_size = 16 * 1024;  // several chunks
  RunRecorder a(s, info(), direct.string(), nullptr, small);
  RunRecorder b(s, info(), threaded.string(), nullptr, small);
  a.log(0.0, LogLevel::Info, "start: test");
  b.log(0.0, LogLevel::Info, "start: test");
  {
    RecorderThread thread(b);
    for (int k = 0; k <= 500; k += 1)
      for (int id : {1, 2, 3}) {
        a.robot_row(id, row(id, k));
        thread.robot_row(id, row(id, k));
        const std::size_t edge = a.edge_index(id == 1 ? 3 : id - 1, id);
        a.edge_step(edge, k, 2 + k % 3, k % 7 == 0);
        thread.edge_step(edge, k, 2 + k % 3, k % 7 == 0);
      }
    // The last event and the summary on the recorder's thread, as consensus-sim does.
    thread.then([](RunRecorder& r) {
      r.log(r.time_reached(), LogLevel::Info, "stop: test");
      r.finish();
    });
    thread.drain();
    EXPECT_EQ(b.time_reached(), a.time_reached());
  }
  a.log(a.time_reached(), LogLevel::Info, "stop: test");
  a.finish();
  const std::string file = bytes_of(direct);
  EXPECT_GT(file.size(), 3 * small.chunk_size / 2);
  EXPECT_EQ(bytes_of(threaded), file);
}

TEST_F(Recording, ItsThreadFailsAtDrainAsTheRecorderWould) {
  const Scenario s = load_scenario_string(kRing);
  RunRecorder r(s, info(), (dir_ / "bad.mcap").string());
  RecorderThread thread(r);
  thread.robot_row(1, row(1, 0));
  thread.robot_row(2, "0,abc");
  try {
    thread.drain();
    FAIL() << "a malformed row was recorded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("robot 2"), std::string::npos) << e.what();
  }
}

TEST_F(Recording, ItsFilesReadBackWithTheirMetadataAndEvents) {
  const Scenario s = load_scenario_string(kRing);
  const fs::path file = dir_ / "run.mcap";
  RunInfo wall = info();
  wall.log_clock = recording::LogClock::Wall;
  wall.wall_start_ns = 1234567890123456789ull;
  recording::McapOptions small;
  small.chunk_size = 16 * 1024;
  {
    RunRecorder r(s, wall, file.string(), nullptr, small);
    r.log(0.0, LogLevel::Info, "start: test");
    for (int k = 0; k <= 500; ++k)
      for (int id : {1, 2, 3}) r.robot_row(id, row(id, k));
    r.log(r.time_reached(), LogLevel::Error, "stop: test");
    r.finish();
  }
  const recording::RecordedFile back = recording::read_recorded_file(file.string(), {"/log"});
  ASSERT_EQ(back.metadata.count("consensus.run"), 1u);
  const auto& m = back.metadata.at("consensus.run");
  EXPECT_EQ(m.at("writer"), "test_recording");
  EXPECT_EQ(m.at("time_origin_ns"), "1234567890123456789");
  EXPECT_EQ(m.at("log_clock").rfind("wall", 0), 0u);
  EXPECT_EQ(m.at("scenario"), s.source_text);
  ASSERT_EQ(back.messages.size(), 2u);
  EXPECT_EQ(back.messages[0].log_time, wall.wall_start_ns);
  EXPECT_NE(back.messages[0].data.find("start: test"), std::string::npos);
  EXPECT_EQ(back.messages[1].log_time, wall.wall_start_ns + 500000000ull);
  EXPECT_NE(back.messages[1].data.find("stop: test"), std::string::npos);
  // Cut short (a killed writer): what is whole is read, nothing throws.
  const std::string bytes = bytes_of(file);
  const fs::path cut = dir_ / "cut.mcap";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  const recording::RecordedFile part =
      recording::read_recorded_file(cut.string(), {"/log", "/robot_1/state"});
  EXPECT_EQ(part.metadata.count("consensus.run"), 1u);
  std::size_t states = 0;
  for (const recording::RecordedMessage& message : part.messages)
    states += message.topic == "/robot_1/state";
  EXPECT_GT(states, 0u);
  EXPECT_LT(states, 501u);
  EXPECT_THROW(recording::read_recorded_file((dir_ / "missing.mcap").string(), {}),
               std::runtime_error);
}

// The /edge schema is what a viewer shows of the channel: at the sender's rows (lockstep
// without a network model) or at the receiver's (with one, and in real time), never both.
TEST_F(Recording, EachEdgeSchemaSaysWhichRowsItsMessagesAre) {
  const Scenario s = load_scenario_string(kRing);
  auto edge_schema = [&](bool constant_edge_delays) {
    RunInfo i = info();
    i.constant_edge_delays = constant_edge_delays;
    const RunRecorder r(s, i, "");
    for (const recording::ChannelSpec& c : r.channels())
      if (c.topic == "/edge/1_to_2") {
        EXPECT_EQ(c.schema_name, "consensus.EdgeSample");
        return nlohmann::json::parse(c.schema);
      }
    ADD_FAILURE() << "no /edge/1_to_2 channel";
    return nlohmann::json::object();
  };
  auto says = [](const nlohmann::json& text, const char* words) {
    return text.get<std::string>().find(words) != std::string::npos;
  };
  const nlohmann::json sender = edge_schema(true), receiver = edge_schema(false);
  ASSERT_TRUE(sender.contains("properties") && receiver.contains("properties"));
  EXPECT_TRUE(says(sender["description"], "at each CSV row of its sender")) << sender;
  EXPECT_FALSE(says(sender["description"], "receiver")) << sender;
  EXPECT_TRUE(says(sender["properties"]["t"]["description"], "sender's row")) << sender;
  EXPECT_TRUE(says(sender["properties"]["applied_delay"]["description"], "constant delay"));
  EXPECT_TRUE(says(sender["properties"]["lost"]["description"], "always false"));
  EXPECT_FALSE(sender["properties"].contains("measured_latency")) << "lockstep measures nothing";
  EXPECT_TRUE(says(receiver["description"], "at each CSV row of its receiver")) << receiver;
  EXPECT_TRUE(says(receiver["properties"]["t"]["description"], "receiver's row")) << receiver;
  EXPECT_TRUE(says(receiver["properties"]["applied_delay"]["description"],
                   "sender's sample of time t - applied_delay"))
      << receiver;
  EXPECT_TRUE(says(receiver["properties"]["lost"]["description"], "due at t")) << receiver;
  EXPECT_TRUE(receiver["properties"].contains("measured_latency")) << receiver;
  for (const nlohmann::json* schema : {&sender, &receiver})
    EXPECT_EQ((*schema)["required"], nlohmann::json::parse(R"(["t","applied_delay","lost"])"));
}

}  // namespace
}  // namespace consensus
