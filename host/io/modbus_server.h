// Modbus TCP framing and connection handling for the operator panel (internal to impasto_io).
//
// One thread, one poll() over the listening socket, a wake-up eventfd and every connection.
// Each connection has its own input and output buffer and its own deadlines, so a client that
// sends a request byte by byte, stops reading its replies or just sits idle never delays the
// others.  What a request means is the hooks' business (modbus_panel.cpp); this file knows the
// MBAP header (Modbus Messaging on TCP/IP Implementation Guide v1.0b, section 3.1.3) and that
// a reply may be deferred until the hooks say it is ready.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "common/result.h"
#include "io/ip_network.h"

namespace impasto::io {

struct ModbusPeer {
  IpAddress address;
  uint16_t port = 0;
  std::string text;  // PeerString(address, port)
};

struct ModbusServerOptions {
  std::string address;
  int port = 0;
  int max_connections = 16;
  std::chrono::milliseconds idle_timeout{60000};
  std::chrono::milliseconds request_timeout{1000};
  std::chrono::milliseconds deferred_timeout{2000};
};

// What the hooks make of one request PDU: the reply PDU now, or a ticket whose reply comes
// later through poll_deferred.
struct ModbusReply {
  std::vector<uint8_t> pdu;
  uint64_t ticket = 0;  // non-zero: deferred
};

struct ModbusServerHooks {
  // A complete request PDU (function code first) from `peer`.  Server thread.
  std::function<ModbusReply(const ModbusPeer& peer, std::span<const uint8_t> pdu)> on_request;
  // The reply for a deferred ticket, or nullopt while it is not ready.  With timed_out the hook
  // must return a reply (and forget the ticket).  Server thread, after every Wake() and deadline.
  std::function<std::optional<std::vector<uint8_t>>(uint64_t ticket, bool timed_out)> poll_deferred;
  // The connection waiting for `ticket` closed; the reply will never be sent.  Server thread.
  std::function<void(uint64_t ticket)> drop_deferred;
};

class ModbusServer {
 public:
  ModbusServer() = default;
  ~ModbusServer();
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  // Binds (SO_REUSEADDR; "::" dual-stack), listens and starts the thread.
  Status Start(const ModbusServerOptions& options, ModbusServerHooks hooks);
  void Stop();
  // Thread-safe: make the server thread ask poll_deferred again now.
  void Wake();
  int port() const { return port_.load(); }

 private:
  struct Connection;
  void Serve();
  void Accept(std::vector<Connection>& conns);
  void CloseConnection(Connection& c);

  ModbusServerOptions options_;
  ModbusServerHooks hooks_;
  int listen_fd_ = -1;
  std::atomic<int> wake_fd_{-1};
  std::atomic<bool> stop_{false};
  std::atomic<int> port_{0};
  std::thread thread_;
  uint64_t next_serial_ = 0;
};

}  // namespace impasto::io
