// IP addresses and CIDR networks (RFC 4632 prefixes, RFC 4291 IPv6 addressing).
#include "io/ip_network.h"

#include <arpa/inet.h>
#include <netinet/in.h>

#include <cstring>

namespace impasto::io {
namespace {

constexpr std::array<uint8_t, 12> kMappedPrefix = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xFF, 0xFF};

bool IsMapped(const IpAddress& a) {
  return a.v6 && std::memcmp(a.bytes.data(), kMappedPrefix.data(), kMappedPrefix.size()) == 0;
}

int MaxPrefix(const IpAddress& a) { return a.v6 ? 128 : 32; }

// The first `bits` bits of a and b agree.
bool SamePrefix(const IpAddress& a, const IpAddress& b, int bits) {
  const int whole = bits / 8;
  if (std::memcmp(a.bytes.data(), b.bytes.data(), static_cast<size_t>(whole)) != 0) return false;
  const int rest = bits % 8;
  if (rest == 0) return true;
  const uint8_t mask = static_cast<uint8_t>(0xFFu << (8 - rest));
  return (a.bytes[static_cast<size_t>(whole)] & mask) ==
         (b.bytes[static_cast<size_t>(whole)] & mask);
}

bool HostBitsZero(const IpAddress& a, int bits) {
  for (int i = bits; i < MaxPrefix(a); ++i) {
    if (a.bytes[static_cast<size_t>(i / 8)] & (0x80u >> (i % 8))) return false;
  }
  return true;
}

}  // namespace

Result<IpAddress> ParseIpAddress(const std::string& text) {
  IpAddress a;
  if (inet_pton(AF_INET, text.c_str(), a.bytes.data()) == 1) return a;
  in6_addr v6{};
  if (inet_pton(AF_INET6, text.c_str(), &v6) == 1) {
    a.v6 = true;
    std::memcpy(a.bytes.data(), &v6, 16);
    return Unmapped(a);
  }
  return MakeError(ErrorCode::kInvalidArgument,
                   "'" + text + "' is not an IPv4 (127.0.0.1) or IPv6 (::1) address", text);
}

IpAddress Unmapped(const IpAddress& address) {
  if (!IsMapped(address)) return address;
  IpAddress v4;
  std::memcpy(v4.bytes.data(), address.bytes.data() + 12, 4);
  return v4;
}

std::string ToString(const IpAddress& address) {
  char buf[INET6_ADDRSTRLEN] = {};
  if (!address.v6) {
    inet_ntop(AF_INET, address.bytes.data(), buf, sizeof(buf));
  } else {
    in6_addr v6{};
    std::memcpy(&v6, address.bytes.data(), 16);
    inet_ntop(AF_INET6, &v6, buf, sizeof(buf));
  }
  return buf;
}

std::string PeerString(const IpAddress& address, uint16_t port) {
  const std::string host = address.v6 ? "[" + ToString(address) + "]" : ToString(address);
  return host + ":" + std::to_string(port);
}

bool IpNetwork::Contains(const IpAddress& address) const {
  const IpAddress a = Unmapped(address);
  return a.v6 == base.v6 && SamePrefix(a, base, prefix_bits);
}

Result<IpNetwork> ParseIpNetwork(const std::string& text) {
  const auto slash = text.find('/');
  IMPASTO_ASSIGN_OR_RETURN(IpAddress base, ParseIpAddress(text.substr(0, slash)));
  IpNetwork net{base, MaxPrefix(base)};
  if (slash == std::string::npos) return net;
  const std::string bits = text.substr(slash + 1);
  const bool digits = !bits.empty() && bits.size() <= 3 &&
                      bits.find_first_not_of("0123456789") == std::string::npos;
  const int n = digits ? std::stoi(bits) : -1;
  if (n < 0 || n > MaxPrefix(base)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "prefix length '/" + bits + "' is not 0.." + std::to_string(MaxPrefix(base)),
                     text);
  }
  if (!HostBitsZero(base, n)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "'" + text + "' has address bits set beyond its /" + std::to_string(n) +
                         " prefix (one host is /" + std::to_string(MaxPrefix(base)) + ")",
                     text);
  }
  net.prefix_bits = n;
  return net;
}

std::string ToString(const IpNetwork& network) {
  return ToString(network.base) + "/" + std::to_string(network.prefix_bits);
}

Result<IpAllowList> IpAllowList::Parse(const std::vector<std::string>& entries) {
  IpAllowList list;
  for (size_t i = 0; i < entries.size(); ++i) {
    auto net = ParseIpNetwork(entries[i]);
    if (!net.ok()) {
      return MakeError(net.error().code, net.error().message,
                       "[" + std::to_string(i) + "] " + entries[i]);
    }
    list.networks_.push_back(*net);
  }
  return list;
}

bool IpAllowList::Allows(const IpAddress& address) const {
  for (const IpNetwork& n : networks_) {
    if (n.Contains(address)) return true;
  }
  return false;
}

}  // namespace impasto::io
