#pragma once
// consensus-clock: the lockstep clock master; returns the process exit code (ExitCode).
#include <chrono>
#include <cstdint>
#include <string>

#include "consensus/runtime/runtime.hpp"

namespace consensus::runtime {

struct ClockOptions {
  std::string scenario_file;
  Connection connection;
  std::int64_t window = 0;
  Timeouts timeouts;
  bool quiet = false;  ///< no progress lines
};
int run_clock(const ClockOptions& options);

}  // namespace consensus::runtime
