// consensus-check SCENARIO: pre-flight report (graph, theorem, initial conditions, step).
// Exit status: 0 ok or warnings only, 1 errors, 2 the scenario does not load.
#include <CLI/CLI.hpp>
#include <iostream>

#include "consensus/preflight.hpp"
#include "consensus/scenario.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Checks a scenario against the assumptions of the paper's theorems."};
  std::string scenario_path;
  app.add_option("scenario", scenario_path, "Scenario YAML file")->required();
  std::int64_t max_steps = consensus::kDefaultMaxSteps;
  app.add_option("--max-steps", max_steps, "Most steps a run may have (horizon / step)")
      ->default_val(max_steps);
  bool realtime = false;
  app.add_flag("--realtime", realtime,
               "Also check what a real-time run (consensus-launch --realtime) needs");
  CLI11_PARSE(app, argc, argv);
  try {
    const consensus::Scenario scenario = consensus::load_scenario_file(scenario_path, max_steps);
    const consensus::PreflightReport report = consensus::preflight(scenario, realtime);
    std::cout << consensus::format_report(report);
    return report.ok() ? 0 : 1;
  } catch (const consensus::ScenarioError& e) {
    std::cerr << "consensus-check: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {  // a defect of the check itself: say so, never abort
    std::cerr << "consensus-check: " << scenario_path << ": the check failed: " << e.what() << "\n";
    return 1;
  }
}
