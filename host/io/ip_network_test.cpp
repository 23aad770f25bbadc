// The write allow-list: addresses and CIDR prefixes (RFC 4632, RFC 4291), and the default list
// that admits exactly 127.0.0.1 and ::1.
#include "io/ip_network.h"

#include <gtest/gtest.h>

#include "io/modbus_panel.h"

namespace impasto::io {
namespace {

IpAddress Addr(const std::string& text) {
  auto a = ParseIpAddress(text);
  EXPECT_TRUE(a.ok()) << text;
  return a.ok() ? *a : IpAddress{};
}

TEST(IpNetworkTest, AddressesRoundTripAndMappedIpv4FoldsToIpv4) {
  EXPECT_EQ(ToString(Addr("127.0.0.2")), "127.0.0.2");
  EXPECT_EQ(ToString(Addr("::1")), "::1");
  EXPECT_EQ(ToString(Addr("fe80:0:0::1")), "fe80::1");  // RFC 5952 shortest form
  EXPECT_EQ(Addr("::ffff:10.1.2.3"), Addr("10.1.2.3"));
  EXPECT_FALSE(Addr("::ffff:10.1.2.3").v6);
  EXPECT_EQ(PeerString(Addr("127.0.0.2"), 50312), "127.0.0.2:50312");
  EXPECT_EQ(PeerString(Addr("::1"), 502), "[::1]:502");
  for (const char* bad : {"", "localhost", "127.0.0.256", "1.2.3", "::1%lo", "[::1]"}) {
    const auto a = ParseIpAddress(bad);
    ASSERT_FALSE(a.ok()) << bad;
    EXPECT_EQ(a.error().code, ErrorCode::kInvalidArgument);
  }
}

TEST(IpNetworkTest, PrefixesMatchOnTheirBitBoundaries) {
  auto net = ParseIpNetwork("10.0.0.0/8");
  ASSERT_TRUE(net.ok());
  EXPECT_TRUE(net->Contains(Addr("10.255.255.255")));
  EXPECT_FALSE(net->Contains(Addr("11.0.0.0")));
  EXPECT_TRUE(net->Contains(Addr("::ffff:10.0.0.7")));  // an IPv4 client on a dual-stack socket
  net = ParseIpNetwork("192.168.4.0/22");               // a boundary inside a byte
  ASSERT_TRUE(net.ok());
  EXPECT_TRUE(net->Contains(Addr("192.168.7.255")));
  EXPECT_FALSE(net->Contains(Addr("192.168.8.0")));
  EXPECT_FALSE(net->Contains(Addr("192.168.3.255")));
  net = ParseIpNetwork("fd00::/8");
  ASSERT_TRUE(net.ok());
  EXPECT_TRUE(net->Contains(Addr("fdab::1")));
  EXPECT_FALSE(net->Contains(Addr("fe00::1")));
  EXPECT_FALSE(net->Contains(Addr("10.0.0.1")));  // families never match each other
  net = ParseIpNetwork("0.0.0.0/0");
  ASSERT_TRUE(net.ok());
  EXPECT_TRUE(net->Contains(Addr("203.0.113.9")));
  EXPECT_EQ(ToString(*ParseIpNetwork("127.0.0.1")), "127.0.0.1/32");  // a bare address: one host
  EXPECT_EQ(ToString(*ParseIpNetwork("::1")), "::1/128");
}

TEST(IpNetworkTest, BadPrefixesAndHostBitsAreRefusedNamingTheEntry) {
  for (const char* bad : {"10.0.0.0/33", "10.0.0.0/", "10.0.0.0/-1", "10.0.0.0/8x", "::/129",
                          "10.0.0.1/8", "fd00::1/8", "nonsense/8"}) {
    const auto n = ParseIpNetwork(bad);
    ASSERT_FALSE(n.ok()) << bad;
    EXPECT_EQ(n.error().code, ErrorCode::kInvalidArgument) << bad;
  }
  const auto list = IpAllowList::Parse({"127.0.0.1", "10.0.0.1/8"});
  ASSERT_FALSE(list.ok());
  EXPECT_EQ(list.error().where, "[1] 10.0.0.1/8");
  EXPECT_NE(list.error().message.find("beyond its /8"), std::string::npos);
}

// The default admits the two loopback hosts only, so tests can use 127.0.0.2 as another host.
TEST(IpNetworkTest, DefaultAllowListAdmitsOnly127001AndIpv6Loopback) {
  const auto list = IpAllowList::Parse(PanelOptions{}.allow_write);
  ASSERT_TRUE(list.ok());
  EXPECT_TRUE(list->Allows(Addr("127.0.0.1")));
  EXPECT_TRUE(list->Allows(Addr("::1")));
  EXPECT_TRUE(list->Allows(Addr("::ffff:127.0.0.1")));
  EXPECT_FALSE(list->Allows(Addr("127.0.0.2")));
  EXPECT_FALSE(list->Allows(Addr("10.0.0.1")));
  EXPECT_FALSE(IpAllowList().Allows(Addr("127.0.0.1")));  // empty: nobody writes
}

}  // namespace
}  // namespace impasto::io
