#pragma once
// Work done where the data arrives. A DataAvailableListener runs a function in the Cyclone
// thread that delivered a sample to a reader (the receive thread for remote writers), which
// saves the wake-up of a thread blocked in a waitset: on a busy or virtualised host that
// context switch costs more than the sample's whole processing.
#include <functional>
#include <utility>

#include "consensus/dds/entity.hpp"
#include "consensus/dds/topic.hpp"

namespace consensus::dds {

/// Calls `on_data` after samples arrived at `reader`, from Cyclone's delivering thread, until
/// destroyed. The destructor removes the listener and waits for a call in progress, so it must
/// not run while holding a lock that `on_data` takes.
/// Rules for `on_data`: it must not throw (an escaping exception terminates the process; it
/// cannot cross the C library), must not delete DDS entities, and should not block: every
/// other packet of this participant waits for it. In particular a write from it must never
/// wait for acknowledgements (the receive thread that would process them is busy here): use
/// KEEP_LAST writers, or the KEEP_ALL profile qos::sample_stream_lossless_writer, whose writes
/// fail at once instead of waiting.
class DataAvailableListener {
 public:
  DataAvailableListener(const detail::ReaderBase& reader, std::function<void()> on_data);
  ~DataAvailableListener();
  DataAvailableListener(const DataAvailableListener&) = delete;
  DataAvailableListener& operator=(const DataAvailableListener&) = delete;

 private:
  Handle reader_;
  std::function<void()> on_data_;
};

}  // namespace consensus::dds
