#pragma once
// consensus-launch: plans, spawns and supervises a run; returns the process exit code (ExitCode).
#include <chrono>
#include <cstdint>
#include <string>

#include "consensus/runtime/runtime.hpp"

namespace consensus::runtime {

struct LaunchOptions {
  std::int64_t max_steps = kDefaultMaxSteps;  ///< --max-steps
  std::string scenario_file;
  std::string out_dir;  ///< "" = runs/<scenario name>
  std::string host;     ///< "" = run every robot locally
  bool overwrite = false;
  std::int64_t window = 0;
  std::uint64_t run_id = 0;  ///< 0 = random (local only: a multi-host run must be given one)
  bool ignore_check = false;
  bool secure = false;              ///< --secure (or the scenario's security.enabled)
  std::string security_dir;         ///< --security-dir (or security.dir); "" = a new CA per run
  std::chrono::seconds timeout{0};  ///< whole-run wall limit; 0 = automatic
  Timeouts timeouts;
  std::string command_line;
};
int run_launch(const LaunchOptions& options);

}  // namespace consensus::runtime
