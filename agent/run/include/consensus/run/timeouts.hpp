#pragma once
// How long the processes of a distributed run wait for one another.
#include <chrono>

namespace consensus::run {

struct Timeouts {
  std::chrono::milliseconds discovery{30000};  ///< peers to match / robots to become ready
  std::chrono::milliseconds stall{30000};      ///< no step possible for this long -> fail
  std::chrono::milliseconds silence{1500};     ///< clock: a robot silent this long has died
  std::chrono::milliseconds heartbeat{200};    ///< agents report at least this often
};

}  // namespace consensus::run
