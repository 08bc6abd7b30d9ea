#pragma once
// How long the processes of a distributed run wait for one another.
#include <chrono>

namespace consensus::run {

/// Real time: how far ahead of its own clock the clock master sets the common start instant
/// (consensus-clock --start-lead; docs/hardware.md, "Real-time mode"): room for the grant to
/// reach every agent and for sample 0 to reach every neighbour. The launcher's clock-offset
/// rules judge against it.
inline constexpr std::chrono::milliseconds kDefaultStartLead{500};

struct Timeouts {
  std::chrono::milliseconds discovery{30000};  ///< peers to match / robots to become ready
  std::chrono::milliseconds stall{30000};      ///< no step possible for this long -> fail
  std::chrono::milliseconds silence{1500};     ///< clock: a robot silent this long has died
  std::chrono::milliseconds heartbeat{200};    ///< agents report at least this often
};

}  // namespace consensus::run
