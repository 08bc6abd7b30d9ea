#include "consensus/net/ipv4.hpp"

#include <cctype>

namespace consensus::net {

std::optional<std::array<int, 4>> parse_ipv4(const std::string& s) {
  std::array<int, 4> octets{};
  std::size_t pos = 0;
  for (int k = 0; k < 4; ++k) {
    if (k > 0) {
      if (pos >= s.size() || s[pos] != '.') return std::nullopt;
      ++pos;
    }
    const std::size_t start = pos;
    int value = 0;
    while (pos < s.size() && std::isdigit(static_cast<unsigned char>(s[pos])) && pos - start < 3) {
      value = value * 10 + (s[pos] - '0');
      ++pos;
    }
    if (pos == start || value > 255) return std::nullopt;
    octets[std::size_t(k)] = value;
  }
  if (pos != s.size()) return std::nullopt;
  return octets;
}

bool is_multicast(const std::string& address) {
  const auto octets = parse_ipv4(address);
  return octets && is_multicast(*octets);
}

}  // namespace consensus::net
