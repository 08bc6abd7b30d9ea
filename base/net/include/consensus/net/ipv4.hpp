#pragma once
// IPv4 addresses: dotted quads parsed strictly, and the one test for multicast (224.0.0.0/4),
// which every layer that refuses multicast (the scenario's hosts, the DDS config, the link's
// UDP endpoints) asks, so they cannot disagree.
#include <array>
#include <cstdint>
#include <optional>
#include <string>

namespace consensus::net {

/// Strict IPv4 dotted quad: four decimal octets 0..255 (at most three digits each), nothing
/// else (no sign, spaces or port).
std::optional<std::array<int, 4>> parse_ipv4(const std::string& address);

/// An address in host byte order (a.b.c.d is a << 24 | b << 16 | c << 8 | d).
constexpr std::uint32_t to_host_order(const std::array<int, 4>& octets) {
  return std::uint32_t(octets[0]) << 24 | std::uint32_t(octets[1]) << 16 |
         std::uint32_t(octets[2]) << 8 | std::uint32_t(octets[3]);
}

/// True for an address (host byte order) in 224.0.0.0/4.
constexpr bool is_multicast(std::uint32_t address) { return (address >> 28) == 0xEu; }
/// True for octets in 224.0.0.0/4.
constexpr bool is_multicast(const std::array<int, 4>& octets) {
  return is_multicast(to_host_order(octets));
}
/// True for a valid dotted quad (parse_ipv4) in 224.0.0.0/4.
bool is_multicast(const std::string& address);

}  // namespace consensus::net
