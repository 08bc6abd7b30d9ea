// consensus-launch SCENARIO [--out DIR] [--host NAME]: a distributed run, one process per robot.
#include <CLI/CLI.hpp>
#include <iostream>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/live/foxglove_server.hpp"
#include "consensus/run/options.hpp"
#include "consensus/run/run_output.hpp"
#include "launcher.hpp"
#include "remote_hosts.hpp"

int main(int argc, char** argv) {
  consensus::launcher::LaunchOptions options;
  CLI::App app{"Starts the clock and one process per robot, supervises them, writes the run."};
  app.add_option("scenario", options.scenario_file, "Scenario YAML file");
  bool version = false, remote = false, remote_preflight = false;
  app.add_flag("--version", version, "Print the version and build id, then exit");
  app.add_option("--ssh-config", options.ssh_config,
                 "ssh_config file for the hosts reached by ssh (ssh -F FILE)");
  // A part of a run started over ssh (docs/architecture.md, "Several machines"): the scenario
  // comes on stdin. Not for users, so not in --help.
  app.add_flag("--remote", remote)->group("");
  app.add_flag("--remote-preflight", remote_preflight)->group("");
  app.add_flag("--security-stdin", options.security_on_stdin)->group("");
  // --realtime: this host's measured clock offset against the clock's host [ns].
  app.add_option("--clock-offset-ns", options.clock_offset_ns)->group("");
  app.add_option("--clock-uncertainty-ns", options.clock_uncertainty_ns)->group("");
  app.add_option("--out,-o", options.out_dir, "Run folder (default: runs/<scenario name>)");
  consensus::run::add_max_steps_option(app, options.max_steps);
  app.add_option("--host", options.host,
                 "Run only the robots (and the clock) that the scenario assigns to this host");
  app.add_flag("--overwrite", options.overwrite, "Replace an existing run folder");
  app.add_option("--window", options.window, "Grant window in steps (0: automatic)");
  app.add_option("--run-id", options.run_id,
                 "Run id (default: random locally, from the scenario with --host)");
  app.add_flag("--dds-trace", options.dds_trace,
               "Each process writes Cyclone's discovery trace to dds-trace-<process>.log");
  app.add_flag("--ignore-check", options.ignore_check, "Run even if consensus-check finds errors");
  app.add_flag("--secure", options.secure,
               "DDS Security: authenticated, encrypted, permissions from the graph "
               "(docs/security.md)");
  app.add_option("--security-dir", options.security_dir,
                 "Secure run with this folder from consensus-security init (implies --secure)");
  long long timeout = 0;
  app.add_option("--timeout", timeout, "Wall-time limit of the whole run [s] (0: automatic)");
  consensus::run::add_seconds_option(app, "--discovery-timeout", options.timeouts.discovery,
                                     "Longest wait for the processes to find each other");
  consensus::run::add_seconds_option(app, "--stall-timeout", options.timeouts.stall,
                                     "Longest time without progress before giving up");
  app.add_flag("--realtime", options.realtime,
               "Run against the wall clock: periodic agents from a common start instant, link "
               "robots on their own clocks (sampled mode)");
  app.add_flag("--per-robot", options.per_robot, "Real time: live progress per robot too");
  app.add_flag("--pin-cpus", options.pin_cpus,
               "Real time: pin each agent to one CPU (round robin)");
  app.add_option("--live", options.live,
                 "Serve the run live over the Foxglove WebSocket protocol at ADDR:PORT "
                 "(docs/recording.md)")
      ->expected(0, 1)
      ->default_str("127.0.0.1:8765");
  CONSENSUS_CLI_PARSE(app, argc, argv);
  if (app.count("--live") && options.live.empty()) options.live = "127.0.0.1:8765";
  if (!options.live.empty()) {
    try {
      consensus::live::ServerOptions checked;
      consensus::live::parse_listen_address(options.live, checked);
    } catch (const std::invalid_argument& e) {
      std::cerr << "consensus-launch: " << e.what() << "\n";
      return consensus::exit_code::kBadInput;
    }
  }
  options.timeout = std::chrono::seconds(timeout);
  options.discovery_timeout_given = app.count("--discovery-timeout") > 0;
  options.stall_timeout_given = app.count("--stall-timeout") > 0;
  options.command_line = consensus::run::join_command_line(argc, argv);
  if (version) {
    std::cout << "consensus-launch: " << consensus::launcher::build_identity() << std::endl;
    return 0;
  }
  if (remote_preflight) return consensus::launcher::run_remote_preflight();
  if (remote) {
    if (options.host.empty() || !options.scenario_file.empty()) {
      std::cerr << "consensus-launch: --remote needs --host and reads the scenario from stdin\n";
      return consensus::exit_code::kBadInput;
    }
    return consensus::launcher::run_remote_part(options);
  }
  if (options.scenario_file.empty()) {
    std::cerr << "consensus-launch: a scenario file is required (see --help)\n";
    return consensus::exit_code::kBadInput;
  }
  return consensus::launcher::run_launch(options);
}
