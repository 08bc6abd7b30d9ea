// consensus::net: dotted quads parsed strictly, and the one multicast test (224.0.0.0/4) that
// the scenario loader, the DDS config and the link's UDP endpoints all ask.
#include <gtest/gtest.h>

#include "consensus/net/ipv4.hpp"

namespace consensus::net {
namespace {

TEST(Ipv4, ParseIsStrict) {
  EXPECT_EQ(parse_ipv4("10.213.0.1"), (std::array<int, 4>{10, 213, 0, 1}));
  EXPECT_EQ(parse_ipv4("255.255.255.255"), (std::array<int, 4>{255, 255, 255, 255}));
  for (const char* bad : {"", "10.0.0", "10.0.0.1.2", "256.0.0.1", " 10.0.0.1", "10.0.0.1 ",
                          "+10.0.0.1", "10.0.0.1:7400", "0010.0.0.1", "10..0.1", "lo"})
    EXPECT_FALSE(parse_ipv4(bad)) << bad;
}

TEST(Ipv4, HostOrderIsTheDottedQuadsNumber) {
  EXPECT_EQ(to_host_order({127, 0, 0, 1}), 0x7F000001u);
  EXPECT_EQ(to_host_order({255, 255, 255, 255}), 0xFFFFFFFFu);
}

// Every form of the predicate draws the same line: 224.0.0.0/4, and nothing around it.
TEST(Ipv4, MulticastIsExactly224Slash4InEveryForm) {
  const std::pair<const char*, bool> cases[] = {
      {"223.255.255.255", false}, {"224.0.0.0", true},  {"239.255.0.1", true},
      {"239.255.255.255", true},  {"240.0.0.0", false}, {"127.0.0.1", false},
      {"255.255.255.255", false}, {"0.0.0.0", false},
  };
  for (const auto& [address, multicast] : cases) {
    const auto octets = parse_ipv4(address);
    ASSERT_TRUE(octets) << address;
    EXPECT_EQ(is_multicast(address), multicast) << address;
    EXPECT_EQ(is_multicast(*octets), multicast) << address;
    EXPECT_EQ(is_multicast(to_host_order(*octets)), multicast) << address;
  }
  EXPECT_FALSE(is_multicast(std::string("224.0.0")));  // not an address
  EXPECT_FALSE(is_multicast(std::string("lo")));
}

}  // namespace
}  // namespace consensus::net
