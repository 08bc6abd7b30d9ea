#pragma once
// What the processes of a distributed run agree on about pacing, without DDS: grant windows,
// sample histories and sample batches. connection.hpp says how a process reaches the others,
// timeouts.hpp how long it waits for them.
#include <cstdint>
#include <vector>

namespace consensus::scenario {
struct Scenario;
}  // namespace consensus::scenario

namespace consensus::run {

/// Steps the clock lets agents run ahead: max(smallest edge delay in steps, kFlowControlFloor).
/// Any window gives the same results (agents wait for the samples they need, SPEC 7.1); the
/// delays are lookahead inside which no agent waits, and the floor keeps a master round trip
/// off the per-step path of zero-delay graphs.
inline constexpr std::int64_t kFlowControlFloor = 1000;
std::int64_t automatic_window(const scenario::Scenario& scenario);
/// `requested` > 0 is used as is; 0 means automatic.
std::int64_t resolve_window(const scenario::Scenario& scenario, std::int64_t requested);
/// Per-robot bound of the DDS sample histories: window, largest delay and slack.
std::int32_t sample_history_limit(const scenario::Scenario& scenario, std::int64_t window);

/// Most steps one sample message carries: 256 steps of a 2-joint arm are 12 kB, inside one
/// 16 kB loopback fragment.
inline constexpr std::int32_t kMaxSampleBatch = 256;
/// Steps each edge's sender collects into one sample message (each edge has its own stream),
/// in the order of `scenario.edges`. An edge leaving the sender's strong component leads to a
/// robot that can never hold the sender up: kMaxSampleBatch. Inside a component the batches
/// share out each cycle's lookahead: b = clamp(L + phi(to) - phi(from), 1, kMaxSampleBatch)
/// with L = max(delay, 1) steps and a potential phi per robot, so the batches around any cycle
/// add up to at most its lookahead and no robot waits, through a cycle, for a sample it holds
/// back itself (proof at Stepper::advance). phi = 0 gives b = L; the potentials are chosen
/// to lower the messages per step, sum 1/b, which lets a zero-delay edge on a cycle with long
/// delays batch several steps. Integer arithmetic only: every process of a run computes the same
/// batches. Everything held is flushed before a robot waits for a grant and at the horizon.
std::vector<std::int32_t> sample_batches(const scenario::Scenario& scenario);
/// The batch of the edge `from` -> `to`; throws std::invalid_argument if there is none.
std::int32_t sample_batch(const scenario::Scenario& scenario, int from, int to);

}  // namespace consensus::run
