#pragma once
// One in-edge's sample stream as the agent relies on it: a single sender, every step once and
// in order (the stream is reliable and has one writer), nothing beyond the run's horizon. The
// rule itself has one home below both this and the wire check: idl/dds's sample_stream.hpp
// (DDS-free). A message that breaks it cannot be dropped (the stream would lose a sample): the
// caller ends the run, naming what was wrong.
#include <cstdint>
#include <stdexcept>

#include "consensus/process/transport.hpp"

namespace consensus::process {

/// A message that does not continue its stream: what() names the sender, the step and why.
struct MalformedSample : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

class SampleStream {
 public:
  /// The stream of robot `sender`, over the steps 0..`last_step`, from step 0 on.
  SampleStream(int sender, std::int64_t last_step) : sender_(sender), last_step_(last_step) {}

  int sender() const { return sender_; }
  /// The step the next message must start at.
  std::int64_t next_step() const { return next_step_; }

  /// Throws MalformedSample unless `batch` names this stream's sender, starts at next_step(),
  /// holds at least one sample and ends at the horizon at the latest; then moves past it.
  void accept(const SampleBatch& batch);

 private:
  int sender_;
  std::int64_t last_step_;
  std::int64_t next_step_ = 0;
};

}  // namespace consensus::process
