// libFuzzer target (built by tests/fuzz; here because only idl/dds/src includes dds.h): an
// AgentSample as it arrives on the wire, through the same steps as in an agent: Cyclone's CDR
// validation (dds_stream_normalize, which the receive path runs before anything is deserialised),
// deserialisation into the generated C struct, then the layer's check and decode
// (wire::for_each_sample). Input: byte 0 picks the dof the receiver expects (1..8) and how far the
// horizon is; the rest is the XCDR1 little-endian payload after the encapsulation header. A crash,
// a sanitizer report or an exception other than wire::Malformed is a finding.
#include <dds/dds.h>
#include <dds/ddsi/ddsi_cdrstream.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "consensus/dds/wire.hpp"

namespace wire = consensus::dds::wire;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1 || size > (1u << 20)) return 0;
  const std::size_t dof = 1 + (data[0] & 7);
  const std::int64_t horizon_ahead = std::int64_t(data[0] >> 3) * 100;
  std::vector<unsigned char> payload(data + 1, data + size);  // normalize works in place
  payload.resize(payload.size() + 1);                         // never a zero-sized buffer
  std::uint32_t offset = 0;
  const std::uint32_t* ops = consensus_wire_AgentSample_desc.m_ops;
  if (!dds_stream_normalize_data(reinterpret_cast<char*>(payload.data()), &offset,
                                 std::uint32_t(payload.size() - 1), false, CDR_ENC_VERSION_1, ops))
    return 0;  // Cyclone drops it before any of our code sees it
  dds_istream_t in{payload.data(), std::uint32_t(payload.size() - 1), 0, CDR_ENC_VERSION_1};
  wire::AgentSample m;
  std::memset(&m, 0, sizeof m);
  dds_stream_read(&in, reinterpret_cast<char*>(&m), ops);
  double sum = 0;  // touches every value the decoder hands out (under ASan)
  try {
    const std::int64_t last =
        m.step > INT64_MAX - horizon_ahead ? INT64_MAX : m.step + horizon_ahead;
    const wire::SampleExpectation expected{m.run_id, m.robot, dof, m.step, last};
    wire::for_each_sample(m, expected, [&](const wire::SampleView& s) {
      for (std::size_t j = 0; j < dof; ++j) {
        if (!std::isfinite(s.q[j]) || !std::isfinite(s.vhat[j]) || !std::isfinite(s.qdot_r[j]))
          __builtin_trap();  // the check promised finite values
        sum += s.q[j] + s.vhat[j] + s.qdot_r[j];
      }
    });
  } catch (const wire::Malformed&) {
  }
  (void)sum;
  dds_sample_free(&m, &consensus_wire_AgentSample_desc, DDS_FREE_CONTENTS);
  return 0;
}
