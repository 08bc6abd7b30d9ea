// consensus-clock SCENARIO: the lockstep clock master of a distributed run.
#include <CLI/CLI.hpp>

#include "clock_master.hpp"
#include "consensus/dds/security.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/run/options.hpp"

int main(int argc, char** argv) {
  consensus::clock::ClockOptions options;
  CLI::App app{"Clock master: admits the robots, grants simulated time, stops the run."};
  app.add_option("scenario", options.scenario_file, "Scenario YAML file")->required();
  app.add_flag("--quiet,-q", options.quiet, "No progress lines");
  consensus::run::add_max_steps_option(app, options.max_steps);
  consensus::run::add_connection_options(app, options.connection, options.window, options.timeouts);
  consensus::run::add_parent_option(app, options.parent_pid);
  app.add_option("--report-fd", options.report_fd,
                 "File descriptor that gets the reason of a failed run (for consensus-launch)");
  app.add_flag("--realtime", options.realtime,
               "Real time: fix a common start instant and only monitor (no grants)");
  app.add_option("--start-lead", options.start_lead,
                 "Real time: the start instant this long after admission [s]")
      ->check(CLI::PositiveNumber);
  app.add_flag("--per-robot", options.per_robot, "Real time: a progress line per robot too");
  CONSENSUS_CLI_PARSE(app, argc, argv);
  options.connection.security_participant = consensus::dds::clock_participant();
  return consensus::clock::run_clock(options);
}
