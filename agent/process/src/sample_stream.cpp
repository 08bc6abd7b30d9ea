#include "consensus/process/sample_stream.hpp"

#include <string>

#include "consensus/dds/sample_stream.hpp"

namespace consensus::process {

// The wire layer's one rule of a stream (DDS-free), so the agent judges exactly as the wire
// check does, over any transport.
void SampleStream::accept(const SampleBatch& batch) {
  const std::string broken =
      dds::wire::stream_break(batch.robot, batch.first_step, batch.count,
                              dds::wire::StreamPosition{sender_, next_step_, last_step_});
  if (!broken.empty()) throw MalformedSample(broken);
  next_step_ = batch.first_step + batch.count;
}

}  // namespace consensus::process
