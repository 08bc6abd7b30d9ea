#pragma once
// Internal: the only place besides the .cpp files of this directory that includes dds.h.
#include <dds/dds.h>

#include <chrono>
#include <string>

#include "consensus/dds/error.hpp"

namespace consensus::dds::detail {

/// Throws Error for a negative Cyclone return code, passes others (handles, counts) through.
inline dds_return_t check(dds_return_t rc, const char* operation) {
  if (rc < 0) throw Error(rc, operation);
  return rc;
}
inline dds_return_t check(dds_return_t rc, const std::string& operation) {
  if (rc < 0) throw Error(rc, operation);
  return rc;
}

/// Non-negative dds_duration_t; DDS_INFINITY is never produced (every wait is bounded).
inline dds_duration_t to_duration(std::chrono::nanoseconds d) {
  return d.count() < 0 ? 0 : static_cast<dds_duration_t>(d.count());
}

}  // namespace consensus::dds::detail
