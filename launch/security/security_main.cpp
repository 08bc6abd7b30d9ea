// consensus-security init SCENARIO --out DIR [--days N]: a security folder (CA, identities,
// governance, permissions that follow the scenario's graph) for secure runs on several hosts
// (docs/security.md); copy it to every host and name it in security.dir or --security-dir.
#include <CLI/CLI.hpp>
#include <iostream>

#include "consensus/error/error.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/scenario/scenario.hpp"
#include "security_material.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Security material for secure consensus runs (docs/security.md)."};
  app.require_subcommand(1);
  CLI::App* init = app.add_subcommand("init", "A new CA with every participant's material");
  std::string scenario_file, out;
  int days = 365;
  init->add_option("scenario", scenario_file, "Scenario YAML file")->required();
  init->add_option("--out,-o", out, "Folder to create (must not exist)")->required();
  init->add_option("--days", days, "Validity of the certificates and permissions [days]")
      ->default_val(days);
  CONSENSUS_CLI_PARSE(app, argc, argv);
  try {
    const consensus::scenario::Scenario scenario =
        consensus::scenario::load_scenario_file(scenario_file);
    consensus::security::create_security_folder(scenario, out, days);
    std::cout << "consensus-security: " << out << ": CA, governance and the material of the clock"
              << " and " << scenario.robots.size() << " robots, valid " << days << " days\n";
    return consensus::exit_code::kSuccess;
  } catch (const std::exception& e) {  // a scenario that does not load: kBadInput
    std::cerr << "consensus-security: " << e.what() << "\n";
    return consensus::error::exit_status_of(e);
  }
}
