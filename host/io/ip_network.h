// IP addresses and CIDR networks, for the Modbus panel's write allow-list.  Plain values, no
// socket types: the server converts its peers' sockaddr inside modbus_server.cpp.
//
// An IPv4 peer that reaches a dual-stack (IPv6) socket arrives as ::ffff:a.b.c.d (RFC 4291
// 2.5.5.2); it is stored as the IPv4 address, so "127.0.0.1/32" matches it either way.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "common/result.h"

namespace impasto::io {

struct IpAddress {
  bool v6 = false;
  std::array<uint8_t, 16> bytes{};  // network order; IPv4 uses the first 4

  friend bool operator==(const IpAddress&, const IpAddress&) = default;
};

// "127.0.0.1", "::1", "fe80::1" (no zone, no brackets).  kInvalidArgument naming `text`.
Result<IpAddress> ParseIpAddress(const std::string& text);
// Dotted quad or RFC 5952 text ("::1").  An IPv4-mapped address never appears: see above.
std::string ToString(const IpAddress& address);
// The address in "127.0.0.2:50312" / "[::1]:50312" form, as the access log writes a peer.
std::string PeerString(const IpAddress& address, uint16_t port);
// Folds ::ffff:a.b.c.d into the IPv4 address a.b.c.d; other addresses unchanged.
IpAddress Unmapped(const IpAddress& address);

struct IpNetwork {
  IpAddress base;       // host bits are zero
  int prefix_bits = 0;  // 0..32 (IPv4) or 0..128 (IPv6)

  bool Contains(const IpAddress& address) const;
};

// "10.0.0.0/8", "::1/128", or a bare address (a /32 or /128).  Host bits set beyond the prefix
// ("10.0.0.1/8") are refused, since the writer most likely meant a single host.
Result<IpNetwork> ParseIpNetwork(const std::string& text);
std::string ToString(const IpNetwork& network);

class IpAllowList {
 public:
  IpAllowList() = default;  // allows nobody
  // Every entry parsed by ParseIpNetwork; the first bad one is the error (where: "[i] text").
  static Result<IpAllowList> Parse(const std::vector<std::string>& entries);

  bool Allows(const IpAddress& address) const;
  const std::vector<IpNetwork>& networks() const { return networks_; }

 private:
  std::vector<IpNetwork> networks_;
};

}  // namespace impasto::io
