// consensus-check SCENARIO: pre-flight report (graph, theorem, initial conditions, step).
// Exit status (consensus/exit_code/exit_code.hpp): 0 ok or warnings only, 4 errors, 2 the scenario
// does not load (or a bad command line), 1 the check itself failed.
#include <CLI/CLI.hpp>
#include <iostream>

#include "consensus/error/error.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/scenario/preflight.hpp"
#include "consensus/scenario/scenario.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Checks a scenario against the assumptions of the paper's theorems."};
  std::string scenario_path;
  app.add_option("scenario", scenario_path, "Scenario YAML file")->required();
  std::int64_t max_steps = consensus::scenario::kDefaultMaxSteps;
  app.add_option("--max-steps", max_steps, "Most steps a run may have (horizon / step)")
      ->default_val(max_steps);
  bool realtime = false;
  app.add_flag("--realtime", realtime,
               "Also check what a real-time run (consensus-launch --realtime) needs");
  CONSENSUS_CLI_PARSE(app, argc, argv);
  try {
    const consensus::scenario::Scenario scenario =
        consensus::scenario::load_scenario_file(scenario_path, max_steps);
    const consensus::scenario::PreflightReport report =
        consensus::scenario::preflight(scenario, realtime);
    std::cout << consensus::scenario::format_report(report);
    return report.ok() ? consensus::exit_code::kSuccess : consensus::exit_code::kPreflightFailed;
  } catch (const consensus::error::Error& e) {  // a scenario that does not load: kBadInput
    std::cerr << "consensus-check: " << e.what() << "\n";
    return e.exit_status();
  } catch (const std::exception& e) {  // a defect of the check itself: say so, never abort
    std::cerr << "consensus-check: " << scenario_path << ": the check failed: " << e.what() << "\n";
    return consensus::exit_code::kFailure;
  }
}
