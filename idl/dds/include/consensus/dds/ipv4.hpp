#pragma once
// IPv4 dotted quads, parsed strictly. One home for the scenario's host addresses and the DDS
// layer's interface and peers, without a dependency on DDS.
#include <array>
#include <optional>
#include <string>

namespace consensus::dds {

/// Strict IPv4 dotted quad: four decimal octets 0..255 (at most three digits each), nothing
/// else (no sign, spaces or port).
std::optional<std::array<int, 4>> parse_ipv4(const std::string& address);

/// True for octets in 224.0.0.0/4.
inline bool is_multicast(const std::array<int, 4>& octets) {
  return octets[0] >= 224 && octets[0] <= 239;
}

/// True for a syntactically valid IPv4 dotted quad in 224.0.0.0/4.
bool is_ipv4_multicast(const std::string& address);

}  // namespace consensus::dds
