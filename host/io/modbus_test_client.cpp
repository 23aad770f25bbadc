// Test clients of the Modbus panel (see modbus_test_client.h).
#include "io/modbus_test_client.h"

#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace impasto::io::testing {
namespace {

using Clock = std::chrono::steady_clock;

bool Fill(const std::string& host, int port, sockaddr_storage* ss, socklen_t* len) {
  *ss = {};
  auto* sin = reinterpret_cast<sockaddr_in*>(ss);
  if (inet_pton(AF_INET, host.c_str(), &sin->sin_addr) == 1) {
    sin->sin_family = AF_INET;
    sin->sin_port = htons(static_cast<uint16_t>(port));
    *len = sizeof(sockaddr_in);
    return true;
  }
  auto* sin6 = reinterpret_cast<sockaddr_in6*>(ss);
  if (inet_pton(AF_INET6, host.c_str(), &sin6->sin6_addr) == 1) {
    sin6->sin6_family = AF_INET6;
    sin6->sin6_port = htons(static_cast<uint16_t>(port));
    *len = sizeof(sockaddr_in6);
    return true;
  }
  return false;
}

// Reads exactly n bytes by `deadline`.
bool ReadExactly(int fd, uint8_t* out, size_t n, Clock::time_point deadline) {
  size_t got = 0;
  while (got < n) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() < 0) return false;
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(left.count())) <= 0) return false;
    const ssize_t r = recv(fd, out + got, n - got, 0);
    if (r <= 0) return false;
    got += static_cast<size_t>(r);
  }
  return true;
}

}  // namespace

int ConnectFrom(const std::string& source, int port, const std::string& host) {
  sockaddr_storage src{}, dst{};
  socklen_t src_len = 0, dst_len = 0;
  if (!Fill(source, 0, &src, &src_len) || !Fill(host, port, &dst, &dst_len)) return -1;
  const int fd = socket(dst.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  const int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
  if (bind(fd, reinterpret_cast<sockaddr*>(&src), src_len) != 0 ||
      connect(fd, reinterpret_cast<sockaddr*>(&dst), dst_len) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

bool SendPdu(int fd, const std::vector<uint8_t>& pdu, uint16_t txn) {
  const size_t length = pdu.size() + 1;
  std::vector<uint8_t> adu = {
      static_cast<uint8_t>(txn >> 8),    static_cast<uint8_t>(txn & 0xFF),    0, 0,
      static_cast<uint8_t>(length >> 8), static_cast<uint8_t>(length & 0xFF), 1};
  adu.insert(adu.end(), pdu.begin(), pdu.end());
  return send(fd, adu.data(), adu.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(adu.size());
}

std::optional<std::vector<uint8_t>> ReceivePdu(int fd, std::chrono::milliseconds timeout,
                                               uint16_t* txn) {
  const auto deadline = Clock::now() + timeout;
  std::array<uint8_t, 7> head{};
  if (!ReadExactly(fd, head.data(), head.size(), deadline)) return std::nullopt;
  const size_t length = static_cast<size_t>(head[4] << 8 | head[5]);
  if (head[2] != 0 || head[3] != 0 || length < 2 || length > 254) return std::nullopt;
  std::vector<uint8_t> pdu(length - 1);
  if (!ReadExactly(fd, pdu.data(), pdu.size(), deadline)) return std::nullopt;
  if (txn != nullptr) *txn = static_cast<uint16_t>(head[0] << 8 | head[1]);
  return pdu;
}

bool ClosedByPeer(int fd, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() < 0) return false;
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(left.count())) <= 0) return false;
    uint8_t byte;
    const ssize_t r = recv(fd, &byte, 1, MSG_DONTWAIT);
    if (r == 0 || (r < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) return true;
  }
}

LibmodbusClient::LibmodbusClient(int port, const std::string& source,
                                 std::chrono::milliseconds response_timeout,
                                 const std::string& host) {
  // libmodbus connects its own socket; to choose the source address, connect one here and hand
  // it over (modbus_set_socket), the way libmodbus's own examples share a socket.
  modbus_t* ctx = modbus_new_tcp_pi(host.c_str(), std::to_string(port).c_str());
  if (ctx == nullptr) return;
  fd_ = ConnectFrom(source, port, host);
  modbus_set_socket(ctx, fd_);
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(response_timeout).count();
  modbus_set_response_timeout(ctx, static_cast<uint32_t>(us / 1000000),
                              static_cast<uint32_t>(us % 1000000));
  ctx_ = ctx;
}

LibmodbusClient::~LibmodbusClient() {
  if (ctx_ == nullptr) return;
  modbus_close(static_cast<modbus_t*>(ctx_));  // closes fd_
  modbus_free(static_cast<modbus_t*>(ctx_));
}

std::optional<ProcessResult> RunMbpoll(const std::string& args) {
#ifdef IMPASTO_MBPOLL
  const std::string command = std::string(IMPASTO_MBPOLL) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return std::nullopt;
  ProcessResult r;
  std::array<char, 512> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
#else
  (void)args;
  return std::nullopt;
#endif
}

FakeDaemonLoop::FakeDaemonLoop(ModbusPanel& panel,
                               std::function<PanelResult(const PanelRequest&)> verdict,
                               std::chrono::milliseconds period)
    : panel_(panel), verdict_(std::move(verdict)), period_(period) {
  thread_ = std::thread([this] {
    while (!stop_.load()) {
      for (const PanelRequest& r : panel_.PollRequests()) {
        {
          std::lock_guard<std::mutex> lock(mu_);
          seen_.push_back(r);
        }
        panel_.Complete(r.id, verdict_(r));
      }
      std::this_thread::sleep_for(period_);
    }
  });
}

FakeDaemonLoop::~FakeDaemonLoop() {
  stop_ = true;
  thread_.join();
}

std::vector<PanelRequest> FakeDaemonLoop::seen() const {
  std::lock_guard<std::mutex> lock(mu_);
  return seen_;
}

}  // namespace impasto::io::testing
