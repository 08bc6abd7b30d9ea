// consensus-robot SCENARIO --id I (--key-fd N | --key-file FILE) [--port P] [--port-fd N]
//                 [--port-file FILE] [--counters FILE] [--free-run]
//
// Stands in for one robot's controller box: owns the simulated arm of robot I (analytic or
// MuJoCo physics per the scenario's hardware.physics) and serves it over the link protocol on
// 127.0.0.1:P (docs/hardware.md, "Cycle"), authenticated with the link key read
// from an inherited pipe (--key-fd, how consensus-launch hands it over) or from a key file of
// this user with mode 0600 (--key-file; docs/hardware.md, "Threat model and keys"). P = 0 binds
// an ephemeral port; the bound port goes to the inherited pipe --port-fd (the launcher's way:
// no file anyone else could plant) or to --port-file (written to FILE.tmp, then renamed: a
// reader never sees half a number). On exit the counters go to --counters as JSON.
#include <sys/prctl.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/plant/hardware_settings.hpp"
#include "consensus/plant/link_key.hpp"
#include "consensus/plant/mujoco_arm.hpp"
#include "consensus/plant/sampled_arm.hpp"
#include "consensus/realtime/realtime.hpp"
#include "consensus/scenario/scenario.hpp"
#include "robot_server.hpp"

using consensus::method::RobotSetup;
using consensus::scenario::kDefaultMaxSteps;
using consensus::scenario::load_scenario_file;
using consensus::scenario::resolve_robot;
using consensus::scenario::Scenario;

namespace {

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) { g_stop = 1; }

/// Writes `text` to path.tmp and renames it to path. False on any failure.
bool write_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) return false;
    out << text;
    out.flush();
    if (!out) return false;
  }
  return std::rename(tmp.c_str(), path.c_str()) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace consensus;
  CLI::App app{
      "consensus-robot: one simulated robot arm behind the link protocol (UDP, 127.0.0.1)"};
  std::string scenario_path, port_file, counters_file;
  int id = 0;
  int port = 0;
  bool free_run = false;
  long parent_pid = 0;
  app.add_option("scenario", scenario_path, "scenario file (YAML)")->required();
  app.add_option("--id", id, "the robot's id in the scenario")->required();
  app.add_option("--port", port, "UDP port on 127.0.0.1 (0: an ephemeral one)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--port-file", port_file, "write the bound port here (atomically)");
  int port_fd = -1, key_fd = -1;
  std::string key_file;
  app.add_option("--port-fd", port_fd, "write the bound port to this inherited file descriptor");
  auto* key_fd_option =
      app.add_option("--key-fd", key_fd, "read the link key from this inherited pipe");
  app.add_option("--key-file", key_file,
                 "read the link key (64 hex digits) from this file (yours, mode 0600)")
      ->excludes(key_fd_option);
  app.add_option("--counters", counters_file, "write the link counters here as JSON on exit");
  app.add_flag("--free-run", free_run,
               "advance every period on the robot's own clock instead of in lockstep");
  app.add_option("--parent-pid", parent_pid,
                 "Exit (SIGTERM) when this process, the launcher, dies; 0: never");
  std::int64_t max_steps = kDefaultMaxSteps;
  app.add_option("--max-steps", max_steps, "Most steps a run may have")->default_val(max_steps);
  CONSENSUS_CLI_PARSE(app, argc, argv);

  const std::string me = "robot " + std::to_string(id);
  std::signal(SIGXFSZ, SIG_IGN);  // a file over the size limit: EFBIG and a message, not death
  if (parent_pid > 0) {
    // The same rule as consensus::run::follow_parent (this layer does not link it).
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (long(getppid()) != parent_pid) {
      std::fprintf(stderr, "%s: the launcher (pid %ld) is gone\n", me.c_str(), parent_pid);
      return exit_code::kFailure;
    }
  }
  // On its own clock the robot is a real-time loop: SCHED_FIFO and locked memory where the host
  // permits (the launcher says once what it does not), before any other thread exists.
  std::string host;
  if (free_run) host = realtime::apply_host_settings({}).summary();
  std::unique_ptr<robot::RobotServer> server;
  try {
    if (key_fd < 0 && key_file.empty())
      throw std::runtime_error(
          "no link key: give --key-fd N (a pipe) or --key-file FILE (docs/hardware.md)");
    const plant::LinkKey key =
        key_fd >= 0 ? plant::read_link_key_fd(key_fd, "--key-fd " + std::to_string(key_fd))
                    : plant::read_link_key_file(key_file);
    const Scenario scenario = load_scenario_file(scenario_path, max_steps);
    const RobotSetup setup = resolve_robot(scenario, id);
    const plant::HardwareSettings& hw = setup.hardware;
    const int substeps = plant::physics_substeps(setup.step, hw.physics_step);
    std::unique_ptr<plant::RobotInterface> arm;
    if (hw.physics == plant::PlantBackend::Mujoco)
      arm = std::make_unique<plant::MujocoArm>(setup.links, setup.model.gravity(), setup.q0,
                                               setup.v0, substeps);
    else
      arm = std::make_unique<plant::AnalyticSampledArm>(setup.model, setup.true_parameters,
                                                        setup.q0, setup.v0, substeps);
    plant::UdpEndpoint endpoint(plant::UdpAddress::loopback(std::uint16_t(port)));
    server = std::make_unique<robot::RobotServer>(std::move(arm), id, setup.step, hw,
                                                  std::move(endpoint), key);
    std::fprintf(stderr, "%s: %s physics, %d substeps of %g s, listening on %s%s\n", me.c_str(),
                 plant::backend_name(hw.physics), substeps, setup.step / substeps,
                 server->local().to_string().c_str(), free_run ? " (free run)" : " (lockstep)");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", me.c_str(), e.what());
    return exit_code::kFailure;
  }
  if (port_fd >= 0) {
    const std::string text = std::to_string(server->local().port) + "\n";
    const bool written = ::write(port_fd, text.data(), text.size()) == ssize_t(text.size());
    ::close(port_fd);
    if (!written) {
      std::fprintf(stderr, "%s: cannot report the port on --port-fd %d\n", me.c_str(), port_fd);
      return exit_code::kFailure;
    }
  }
  if (!port_file.empty() &&
      !write_atomically(port_file, std::to_string(server->local().port) + "\n")) {
    std::fprintf(stderr, "%s: cannot write the port file %s\n", me.c_str(), port_file.c_str());
    return exit_code::kFailure;
  }

  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = 0;  // no SA_RESTART: a signal cuts a wait short
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  const int code = server->run(free_run, &g_stop);
  if (!host.empty()) server->set_host_note(host);
  if (!counters_file.empty() && !write_atomically(counters_file, server->counters_json() + "\n"))
    std::fprintf(stderr, "%s: cannot write the counters to %s\n", me.c_str(),
                 counters_file.c_str());
  return code;
}
