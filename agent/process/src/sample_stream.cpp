#include "consensus/process/sample_stream.hpp"

#include <string>

namespace consensus::process {

void SampleStream::accept(const SampleBatch& batch) {
  const std::string where = "malformed sample message from robot " + std::to_string(batch.robot) +
                            " at step " + std::to_string(batch.first_step);
  if (batch.robot != sender_)
    throw MalformedSample(where + " on the stream of robot " + std::to_string(sender_));
  if (batch.count < 1)
    throw MalformedSample(where + ": count " + std::to_string(batch.count) + " (at least 1)");
  if (batch.first_step != next_step_)
    throw MalformedSample(where + ": the stream is at step " + std::to_string(next_step_) +
                          (batch.first_step < next_step_ ? " (a repeated or forged sample)"
                                                         : " (samples missing, or forged ahead)"));
  // The range first, so that the arithmetic below cannot overflow for a forged step near 2^63.
  if (batch.first_step < 0 || batch.first_step > last_step_)
    throw MalformedSample(where + ": outside the run's steps 0.." + std::to_string(last_step_));
  if (std::int64_t(batch.count) - 1 > last_step_ - batch.first_step)
    throw MalformedSample(where + ": " + std::to_string(batch.count) +
                          " samples reach beyond the horizon " + std::to_string(last_step_));
  next_step_ = batch.first_step + batch.count;
}

}  // namespace consensus::process
