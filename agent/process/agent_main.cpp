// consensus-agent SCENARIO --id I: one robot of a distributed run (normally started by
// consensus-launch).
#include <CLI/CLI.hpp>

#include "agent_process.hpp"
#include "consensus/dds/security.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/run/options.hpp"

int main(int argc, char** argv) {
  consensus::run::AgentOptions options;
  CLI::App app{"One robot as its own process: plant, observer and controller over DDS."};
  app.add_option("scenario", options.scenario_file, "Scenario YAML file")->required();
  app.add_option("--id", options.robot, "Robot id")->required();
  app.add_option("--out", options.out_dir, "Run folder to write robot_<id>.csv into")->required();
  app.add_option("--robot-address", options.robot_address,
                 "Link robots: IP:PORT of the robot side (default: the scenario's address)");
  app.add_option("--link-key-fd", options.link_key_fd,
                 "Link robots: read the link key from this inherited pipe (the launcher's)");
  app.add_option("--report-fd", options.report_fd,
                 "Write the reason of a failure to this inherited pipe (the launcher's)");
  consensus::run::add_max_steps_option(app, options.max_steps);
  consensus::run::add_connection_options(app, options.connection, options.window, options.timeouts);
  consensus::run::add_parent_option(app, options.parent_pid);
  app.add_flag("--realtime", options.realtime,
               "Run against the wall clock from the clock's start instant (sampled mode)");
  app.add_option("--cpu", options.cpu, "Real time: pin this process to CPU N");
  app.add_option("--clock-offset-ns", options.clock_offset_ns,
                 "Real time: this host's CLOCK_MONOTONIC minus the clock host's [ns] (the "
                 "launcher measures it; docs/hardware.md, \"Several hosts\")");
  app.add_option("--clock-uncertainty-ns", options.clock_uncertainty_ns,
                 "Real time: the uncertainty of --clock-offset-ns [ns]");
  CONSENSUS_CLI_PARSE(app, argc, argv);
  options.connection.security_participant = consensus::dds::robot_participant(options.robot);
  return consensus::run::run_agent(options);
}
