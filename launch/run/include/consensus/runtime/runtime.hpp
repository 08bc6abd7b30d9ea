#pragma once
// What the processes of a distributed run agree on without DDS: exit codes, how a process
// reaches the others, timeouts, grant windows and sample batches. Each process declares its own
// entry point (agent_process.hpp, clock_master.hpp, launcher.hpp).
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "consensus/exit_code.hpp"
#include "consensus/scenario.hpp"

namespace consensus::runtime {

/// The names the processes of a run use for the project's one table (consensus/exit_code.hpp).
enum ExitCode : int {
  kSuccess = exit_code::kSuccess,
  kFailure = exit_code::kFailure,    ///< this process failed (numerics, DDS, timeout, refused peer)
  kBadInput = exit_code::kBadInput,  ///< bad command line, scenario or --out
  kStoppedByClock = exit_code::kStoppedByOther,  ///< another process failed, the clock stopped
  kInterrupted = exit_code::kInterrupted,        ///< SIGINT / SIGTERM
};

/// Steps the clock lets agents run ahead: max(smallest edge delay in steps, kFlowControlFloor).
/// Any window gives the same results (docs/method.md §6.2: agents wait for the samples they
/// need); the delays are lookahead inside which no agent waits, and the floor keeps a master
/// round trip off the per-step path of zero-delay graphs.
inline constexpr std::int64_t kFlowControlFloor = 1000;
std::int64_t automatic_window(const Scenario& scenario);
/// `requested` > 0 is used as is; 0 means automatic.
std::int64_t resolve_window(const Scenario& scenario, std::int64_t requested);
/// Per-robot bound of the DDS sample histories: window, largest delay and slack.
std::int32_t sample_history_limit(const Scenario& scenario, std::int64_t window);

/// Most steps one sample message carries: 256 steps of a 2-joint arm are 12 kB, inside one
/// 16 kB loopback fragment.
inline constexpr std::int32_t kMaxSampleBatch = 256;
/// Steps each edge's sender collects into one sample message (each edge has its own stream),
/// in the order of `scenario.edges`. An edge leaving the sender's strong component leads to a
/// robot that can never hold the sender up: kMaxSampleBatch. Inside a component the batches
/// share out each cycle's lookahead: b = clamp(L + phi(to) - phi(from), 1, kMaxSampleBatch)
/// with L = max(delay, 1) steps and a potential phi per robot, so the batches around any cycle
/// add up to at most its lookahead and no robot waits, through a cycle, for a sample it holds
/// back itself (proof at AgentProcess::advance). phi = 0 gives b = L; the potentials are chosen
/// to lower the messages per step, sum 1/b, which lets a zero-delay edge on a cycle with long
/// delays batch several steps. Integer arithmetic only: every process of a run computes the same
/// batches. Everything held is flushed before a robot waits for a grant and at the horizon.
std::vector<std::int32_t> sample_batches(const Scenario& scenario);
/// The batch of the edge `from` -> `to`; throws std::invalid_argument if there is none.
std::int32_t sample_batch(const Scenario& scenario, int from, int to);

/// How a process reaches the others of its run.
struct Connection {
  std::string dds_config_file;  ///< Cyclone XML written by the launcher; "" = loopback default
  std::uint32_t domain_id = 0;
  std::uint64_t run_id = 0;  ///< 0 = derived from the scenario hash
  /// Secure run: the security folder (dds::security_files) and this process's participant
  /// name in it ("clock", "robot_3"); "" = a plain run.
  std::string security_dir;
  std::string security_participant;
};
/// The run id a Connection resolves to for `scenario`.
std::uint64_t resolve_run_id(const Connection& connection, const Scenario& scenario);

struct Timeouts {
  std::chrono::milliseconds discovery{30000};  ///< peers to match / robots to become ready
  std::chrono::milliseconds stall{30000};      ///< no step possible for this long -> fail
  std::chrono::milliseconds silence{1500};     ///< clock: a robot silent this long has died
  std::chrono::milliseconds heartbeat{200};    ///< agents report at least this often
};

}  // namespace consensus::runtime
