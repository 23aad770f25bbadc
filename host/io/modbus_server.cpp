// Modbus TCP server loop: poll() over every connection, per-connection buffers and deadlines.
#include "io/modbus_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>

namespace impasto::io {
namespace {

using Clock = std::chrono::steady_clock;

// MBAP header: transaction id (2), protocol id (2, 0 = Modbus), length (2: unit id + PDU),
// unit id (1).  A PDU is at most 253 bytes, so an ADU at most 260.
constexpr size_t kMbapBytes = 7;
constexpr size_t kMaxAduBytes = 260;
constexpr uint16_t kMinLength = 2;    // unit id + function code
constexpr uint16_t kMaxLength = 254;  // unit id + 253-byte PDU
// Two ADUs: a client may send its next request before reading the reply to the last one.
constexpr size_t kInCapacity = 2 * kMaxAduBytes;
constexpr auto kMaxPollWait = std::chrono::milliseconds(1000);

std::string Where(const std::string& address, int port) {
  return "modbus tcp " + address + ":" + std::to_string(port);
}

ModbusPeer PeerOf(const sockaddr_storage& ss) {
  ModbusPeer p;
  if (ss.ss_family == AF_INET) {
    const auto* sin = reinterpret_cast<const sockaddr_in*>(&ss);
    std::memcpy(p.address.bytes.data(), &sin->sin_addr, 4);
    p.port = ntohs(sin->sin_port);
  } else if (ss.ss_family == AF_INET6) {
    const auto* sin6 = reinterpret_cast<const sockaddr_in6*>(&ss);
    p.address.v6 = true;
    std::memcpy(p.address.bytes.data(), &sin6->sin6_addr, 16);
    p.address = Unmapped(p.address);
    p.port = ntohs(sin6->sin6_port);
  }
  p.text = PeerString(p.address, p.port);
  return p;
}

}  // namespace

struct ModbusServer::Connection {
  int fd = -1;
  ModbusPeer peer;
  uint64_t serial = 0;  // accept order, to break ties between equally idle connections
  std::array<uint8_t, kInCapacity> in{};
  size_t in_len = 0;
  std::vector<uint8_t> out;
  size_t out_sent = 0;
  Clock::time_point last_request;                  // accepted, or its last complete request
  std::optional<Clock::time_point> partial_since;  // waiting for the rest of a request
  uint64_t ticket = 0;                             // a deferred reply is outstanding
  Clock::time_point ticket_deadline;
  uint16_t transaction = 0;  // of the deferred request
  uint8_t unit = 0;
  bool closed = false;

  bool Sending() const { return out_sent < out.size(); }

  void QueueReply(uint16_t txn, uint8_t unit_id, const std::vector<uint8_t>& pdu) {
    const size_t length = pdu.size() + 1;
    out.assign({static_cast<uint8_t>(txn >> 8), static_cast<uint8_t>(txn & 0xFF), 0, 0,
                static_cast<uint8_t>(length >> 8), static_cast<uint8_t>(length & 0xFF), unit_id});
    out.insert(out.end(), pdu.begin(), pdu.end());
    out_sent = 0;
    Flush();
  }

  void Flush() {
    while (!closed && Sending()) {
      const ssize_t n =
          send(fd, out.data() + out_sent, out.size() - out_sent, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        out_sent += static_cast<size_t>(n);
      } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        return;  // POLLOUT will say when
      } else if (n < 0 && errno == EINTR) {
        continue;
      } else {
        closed = true;
      }
    }
  }

  void Read() {
    while (!closed && in_len < in.size()) {
      const ssize_t n = recv(fd, in.data() + in_len, in.size() - in_len, MSG_DONTWAIT);
      if (n > 0) {
        in_len += static_cast<size_t>(n);
      } else if (n == 0) {
        closed = true;  // EOF: replies still owed are dropped with the connection
      } else if (errno == EINTR) {
        continue;
      } else {
        if (errno != EAGAIN && errno != EWOULDBLOCK) closed = true;
        return;
      }
    }
  }

  // The earliest time this connection needs attention without any I/O.
  Clock::time_point Deadline(const ModbusServerOptions& o) const {
    Clock::time_point t = Clock::time_point::max();
    if (partial_since) t = std::min(t, *partial_since + o.request_timeout);
    if (ticket != 0)
      t = std::min(t, ticket_deadline);
    else
      t = std::min(t, last_request + o.idle_timeout);
    return t;
  }
};

ModbusServer::~ModbusServer() {
  Stop();
  if (wake_fd_.load() >= 0) close(wake_fd_.load());
}

Status ModbusServer::Start(const ModbusServerOptions& options, ModbusServerHooks hooks) {
  const std::string where = Where(options.address, options.port);
  if (thread_.joinable()) {
    return MakeError(ErrorCode::kInvalidArgument, "the panel server is already running", where);
  }
  if (options.port < 0 || options.port > 65535) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "port " + std::to_string(options.port) + " is outside 0..65535", where);
  }
  if (options.max_connections < 1) {
    return MakeError(ErrorCode::kInvalidArgument, "max_connections must be at least 1", where);
  }
  auto addr = ParseIpAddress(options.address);
  if (!addr.ok()) return MakeError(ErrorCode::kInvalidArgument, addr.error().message, where);

  sockaddr_storage ss{};
  socklen_t ss_len = 0;
  if (!addr->v6) {
    auto* sin = reinterpret_cast<sockaddr_in*>(&ss);
    sin->sin_family = AF_INET;
    sin->sin_port = htons(static_cast<uint16_t>(options.port));
    std::memcpy(&sin->sin_addr, addr->bytes.data(), 4);
    ss_len = sizeof(sockaddr_in);
  } else {
    auto* sin6 = reinterpret_cast<sockaddr_in6*>(&ss);
    sin6->sin6_family = AF_INET6;
    sin6->sin6_port = htons(static_cast<uint16_t>(options.port));
    std::memcpy(&sin6->sin6_addr, addr->bytes.data(), 16);
    ss_len = sizeof(sockaddr_in6);
  }
  const int fd = socket(ss.ss_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo, std::string("cannot create a socket: ") + std::strerror(errno),
                     where);
  }
  const int one = 1, zero = 0;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  // "::" then also takes IPv4 clients (as ::ffff:a.b.c.d), whatever the system default is.
  if (addr->v6) setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &zero, sizeof(zero));
  if (bind(fd, reinterpret_cast<sockaddr*>(&ss), ss_len) != 0 || listen(fd, 64) != 0) {
    const int err = errno;
    close(fd);
    return MakeError(
        ErrorCode::kIo,
        std::string("cannot listen (port in use, or address not local?): ") + std::strerror(err),
        where);
  }
  sockaddr_storage bound{};
  socklen_t len = sizeof(bound);
  getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &len);
  // Created once and kept until the destructor, so Wake() from another thread never races
  // with Stop() closing it.
  if (wake_fd_.load() < 0) {
    const int wake = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (wake < 0) {
      const int err = errno;
      close(fd);
      return MakeError(ErrorCode::kIo,
                       std::string("cannot create the wake-up eventfd: ") + std::strerror(err),
                       where);
    }
    wake_fd_ = wake;
  }
  options_ = options;
  hooks_ = std::move(hooks);
  listen_fd_ = fd;
  port_ = PeerOf(bound).port;
  stop_ = false;
  thread_ = std::thread([this] { Serve(); });
  return OkStatus();
}

void ModbusServer::Stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  Wake();
  thread_.join();
  close(listen_fd_);
  listen_fd_ = -1;
  port_ = 0;
}

void ModbusServer::Wake() {
  const uint64_t one = 1;
  // A failed write means the counter is already non-zero: a wake-up is pending anyway.
  const int fd = wake_fd_.load();
  if (fd >= 0) {
    [[maybe_unused]] const ssize_t n = write(fd, &one, sizeof(one));
  }
}

void ModbusServer::CloseConnection(Connection& c) {
  if (c.fd < 0) return;
  if (c.ticket != 0 && hooks_.drop_deferred) hooks_.drop_deferred(c.ticket);
  c.ticket = 0;
  close(c.fd);
  c.fd = -1;
  c.closed = true;
}

void ModbusServer::Accept(std::vector<Connection>& conns) {
  for (;;) {
    sockaddr_storage ss{};
    socklen_t len = sizeof(ss);
    const int fd =
        accept4(listen_fd_, reinterpret_cast<sockaddr*>(&ss), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;  // EAGAIN: no more waiting; anything else: try at the next poll
    if (static_cast<int>(conns.size()) >= options_.max_connections) {
      // Evict the connection idle longest (no complete request for the longest time), so a
      // crowd of idle or stalled clients cannot lock a real panel out.  One waiting for the
      // daemon's answer to a command is not idle.
      auto victim = conns.end();
      for (auto it = conns.begin(); it != conns.end(); ++it) {
        if (it->ticket != 0) continue;
        if (victim == conns.end() || it->last_request < victim->last_request ||
            (it->last_request == victim->last_request && it->serial < victim->serial)) {
          victim = it;
        }
      }
      if (victim == conns.end()) {
        close(fd);
        continue;
      }
      CloseConnection(*victim);
      conns.erase(victim);
    }
    // Replies are one small send each; without this, Nagle plus the client's delayed ACK can
    // hold a reply back by ~40 ms.
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
    Connection c;
    c.fd = fd;
    c.peer = PeerOf(ss);
    c.serial = next_serial_++;
    c.last_request = Clock::now();
    conns.push_back(std::move(c));
  }
}

void ModbusServer::Serve() {
  std::vector<Connection> conns;
  std::vector<pollfd> fds;
  conns.reserve(static_cast<size_t>(options_.max_connections) + 1);
  while (!stop_.load()) {
    auto now = Clock::now();
    fds.clear();
    fds.push_back({listen_fd_, POLLIN, 0});
    fds.push_back({wake_fd_.load(), POLLIN, 0});
    Clock::time_point next = now + kMaxPollWait;
    for (const Connection& c : conns) {
      short events = 0;
      if (c.Sending()) {
        events = POLLOUT;
      } else if (c.ticket == 0 && c.in_len < c.in.size()) {
        events = POLLIN;
      }
      fds.push_back({c.fd, events, 0});
      next = std::min(next, c.Deadline(options_));
    }
    const auto wait = std::chrono::ceil<std::chrono::milliseconds>(next - now);
    const int timeout_ms =
        static_cast<int>(std::clamp<int64_t>(wait.count(), 0, kMaxPollWait.count()));
    if (poll(fds.data(), fds.size(), timeout_ms) < 0 && errno != EINTR) continue;
    if (stop_.load()) break;
    if (fds[1].revents & POLLIN) {
      uint64_t count = 0;
      [[maybe_unused]] const ssize_t n = read(wake_fd_.load(), &count, sizeof(count));
    }
    now = Clock::now();
    for (size_t i = 0; i < conns.size(); ++i) {
      Connection& c = conns[i];
      const short re = fds[i + 2].revents;
      if (re & (POLLERR | POLLNVAL)) c.closed = true;
      if (re & POLLOUT) c.Flush();
      if (re & (POLLIN | POLLHUP)) c.Read();
    }
    for (Connection& c : conns) {
      if (c.closed || c.ticket == 0) continue;
      auto reply = hooks_.poll_deferred(c.ticket, now >= c.ticket_deadline);
      if (reply) {
        c.ticket = 0;
        c.QueueReply(c.transaction, c.unit, *reply);
      }
    }
    for (Connection& c : conns) {
      // One request at a time per connection: the next is parsed once the last reply is out.
      while (!c.closed && c.ticket == 0 && !c.Sending() && c.in_len >= kMbapBytes) {
        const uint16_t txn = static_cast<uint16_t>(c.in[0] << 8 | c.in[1]);
        const uint16_t protocol = static_cast<uint16_t>(c.in[2] << 8 | c.in[3]);
        const uint16_t length = static_cast<uint16_t>(c.in[4] << 8 | c.in[5]);
        if (protocol != 0 || length < kMinLength || length > kMaxLength) {
          c.closed = true;  // not Modbus, or framing lost: nothing after it can be trusted
          break;
        }
        const size_t total = 6 + length;
        if (c.in_len < total) break;
        const uint8_t unit = c.in[6];
        const ModbusReply reply = hooks_.on_request(
            c.peer, std::span<const uint8_t>(c.in.data() + kMbapBytes, length - 1u));
        std::memmove(c.in.data(), c.in.data() + total, c.in_len - total);
        c.in_len -= total;
        c.partial_since.reset();
        c.last_request = now;
        if (reply.ticket != 0) {
          c.ticket = reply.ticket;
          c.ticket_deadline = now + options_.deferred_timeout;
          c.transaction = txn;
          c.unit = unit;
        } else {
          c.QueueReply(txn, unit, reply.pdu);
        }
      }
      if (!c.closed && c.in_len > 0 && c.ticket == 0 && !c.Sending() && !c.partial_since) {
        c.partial_since = now;
      }
      // A request must arrive whole within request_timeout (a slowloris client trickling bytes
      // is dropped), and a connection without a complete request for idle_timeout is closed.
      if (c.partial_since && now - *c.partial_since >= options_.request_timeout) c.closed = true;
      if (c.ticket == 0 && now - c.last_request >= options_.idle_timeout) c.closed = true;
    }
    for (Connection& c : conns) {
      if (c.closed) CloseConnection(c);
    }
    std::erase_if(conns, [](const Connection& c) { return c.fd < 0; });
    if (fds[0].revents & POLLIN) Accept(conns);
  }
  for (Connection& c : conns) CloseConnection(c);
}

}  // namespace impasto::io
