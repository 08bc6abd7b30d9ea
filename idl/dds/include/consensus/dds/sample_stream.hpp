#pragma once
// The rule of one sender's sample stream, without DDS: a single sender, every step once and in
// order (the stream is reliable and has one writer), at least one sample per message, nothing
// beyond the run's horizon. Its one home: the wire layer's check of a received message
// (wire::check_agent_sample) and the agent's SampleStream (agent/process, which sees no DDS
// type) both apply it, so they cannot disagree. A message that breaks it cannot be dropped
// (the stream would lose a sample): the receiver ends the run, naming what was wrong.
#include <cstdint>
#include <string>

namespace consensus::dds::wire {

/// Where one sender's stream is.
struct StreamPosition {
  std::int32_t robot = 0;      ///< the sender of this stream
  std::int64_t next_step = 0;  ///< the step the next message must start at
  std::int64_t last_step = 0;  ///< the horizon: no sample index beyond it
};

/// Why a message of robot `robot` with `count` samples from `first_step` on does not continue
/// the stream at `at` ("malformed sample message from robot 4 at step 30: the stream is at step
/// 29 (samples missing, or forged ahead)"); "" if it does.
inline std::string stream_break(std::int32_t robot, std::int64_t first_step, std::int32_t count,
                                const StreamPosition& at) {
  const std::string where = "malformed sample message from robot " + std::to_string(robot) +
                            " at step " + std::to_string(first_step);
  if (robot != at.robot) return where + " on the stream of robot " + std::to_string(at.robot);
  if (count < 1) return where + ": count " + std::to_string(count) + " (at least 1)";
  if (first_step != at.next_step)
    return where + ": the stream is at step " + std::to_string(at.next_step) +
           (first_step < at.next_step ? " (a repeated or forged sample)"
                                      : " (samples missing, or forged ahead)");
  // The range first, so that the arithmetic below cannot overflow for a forged step near 2^63.
  if (first_step < 0 || first_step > at.last_step)
    return where + ": outside the run's steps 0.." + std::to_string(at.last_step);
  if (std::int64_t(count) - 1 > at.last_step - first_step)
    return where + ": " + std::to_string(count) + " samples reach beyond the horizon " +
           std::to_string(at.last_step);
  return {};
}

}  // namespace consensus::dds::wire
