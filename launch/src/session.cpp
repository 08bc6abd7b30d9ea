#include "consensus/runtime/session.hpp"

#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace consensus::runtime {

std::atomic<bool> stop_requested{false};

namespace {
extern "C" void on_stop_signal(int) { stop_requested.store(true); }
}  // namespace

void install_stop_signals() {
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

std::optional<Scenario> load_scenario_or_log(const std::string& file, const std::string& program) {
  try {
    return load_scenario_file(file);
  } catch (const std::exception& e) {
    log_line(program + ": " + e.what());
    return std::nullopt;
  }
}

std::string seconds_text(std::chrono::milliseconds duration) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g s", double(duration.count()) / 1000.0);
  return buffer;
}

void log_line(const std::string& line) {
  const std::string text = line + "\n";
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(STDERR_FILENO, text.data() + done, text.size() - done);
    if (n <= 0) return;
    done += std::size_t(n);
  }
}

std::string run_tag(std::uint64_t run_id) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "consensus-%016llx",
                static_cast<unsigned long long>(run_id));
  return buffer;
}

std::string connection_xml(const Connection& connection, std::uint64_t run_id) {
  if (connection.dds_config_file.empty()) {
    dds::NetworkConfig config;  // loopback only, multicast off
    config.tag = run_tag(run_id);
    config.max_participant_index = dds::participant_index_for(32);
    return dds::cyclone_xml(config);
  }
  std::ifstream in(connection.dds_config_file);
  if (!in) throw std::runtime_error("cannot read DDS config " + connection.dds_config_file);
  std::ostringstream xml;
  xml << in.rdbuf();
  return xml.str();
}

Session::Session(const Connection& connection, std::uint64_t run)
    : run_id(run),
      domain(connection.domain_id, connection_xml(connection, run)),
      participant(domain),
      hello(participant, dds::wire::kHelloTopic),
      grant(participant, dds::wire::kGrantTopic),
      progress(participant, dds::wire::kProgressTopic),
      stop(participant, dds::wire::kStopTopic) {}

std::string Session::sample_topic_name(int robot) {
  return std::string(dds::wire::kAgentSampleTopic) + "_r" + std::to_string(robot);
}

dds::wire::Progress make_progress(std::uint64_t run_id, int robot, std::int64_t step,
                                  std::int32_t status, const std::string& message,
                                  const std::vector<double>& q) {
  dds::wire::Progress p{};
  p.robot = robot;
  p.run_id = run_id;
  p.completed_step = step;
  p.status = status;
  p.message = dds::wire::borrow(message);
  p.q = dds::wire::borrow(q);
  return p;
}

}  // namespace consensus::runtime
