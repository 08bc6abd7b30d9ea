#pragma once
// Command-line options shared by consensus-agent and consensus-clock.
#include <CLI/CLI.hpp>
#include <chrono>
#include <memory>

#include "consensus/run/connection.hpp"
#include "consensus/run/timeouts.hpp"

namespace consensus::run {

inline void add_seconds_option(CLI::App& app, const std::string& name,
                               std::chrono::milliseconds& target, const std::string& help) {
  auto seconds = std::make_shared<double>(double(target.count()) / 1000.0);
  app.add_option_function<double>(
         name,
         [&target](double value) {
           target = std::chrono::milliseconds(static_cast<long long>(value * 1000.0));
         },
         help + " [s]")
      ->default_val(*seconds)
      ->check(CLI::PositiveNumber);
}

/// --parent-pid: set by consensus-launch (follow_parent in process.hpp).
inline void add_parent_option(CLI::App& app, long& parent) {
  app.add_option("--parent-pid", parent,
                 "Exit (SIGTERM) when this process, the launcher, dies; 0: never");
}

inline void add_max_steps_option(CLI::App& app, std::int64_t& max_steps) {
  app.add_option("--max-steps", max_steps,
                 "Most steps a run may have (horizon / step, and any delay)")
      ->default_val(max_steps);
}

inline void add_connection_options(CLI::App& app, Connection& connection, std::int64_t& window,
                                   Timeouts& timeouts) {
  app.add_option("--run-id", connection.run_id,
                 "Run id shared by all processes (0: from the scenario)");
  app.add_option("--domain", connection.domain_id, "DDS domain id");
  app.add_option("--dds-config", connection.dds_config_file,
                 "Cyclone DDS XML config (default: loopback only)");
  app.add_option("--security", connection.security_dir,
                 "Secure run: folder of the run's CA, identities and permissions "
                 "(docs/security.md)");
  app.add_option("--window", window, "Grant window in steps (0: automatic)");
  add_seconds_option(app, "--discovery-timeout", timeouts.discovery,
                     "Longest wait for the other processes of the run");
  add_seconds_option(app, "--stall-timeout", timeouts.stall,
                     "Longest time without progress before giving up");
}

}  // namespace consensus::run
