// Clients for the panel's tests, all independent of the server's own code: libmodbus's client
// (optionally over a socket bound to another loopback address, so it arrives as "another
// host"), raw MBAP sockets for what libmodbus will not send (FC 0x17 from a chosen address, a
// request trickled byte by byte), mbpoll as a separate process, and a stand-in for the
// daemon's loop that answers PollRequests().
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "io/modbus_panel.h"

namespace impasto::io::testing {

// A libmodbus TCP client of 127.0.0.1:port whose socket is bound to `source` first
// ("127.0.0.2" looks like another host to the allow-list).  IPv6: host "::1", source "::1".
class LibmodbusClient {
 public:
  explicit LibmodbusClient(
      int port, const std::string& source = "127.0.0.1",
      std::chrono::milliseconds response_timeout = std::chrono::milliseconds(3000),
      const std::string& host = "127.0.0.1");
  ~LibmodbusClient();
  LibmodbusClient(const LibmodbusClient&) = delete;
  LibmodbusClient& operator=(const LibmodbusClient&) = delete;

  bool connected() const { return ctx_ != nullptr && fd_ >= 0; }
  void* ctx() { return ctx_; }  // modbus_t*

 private:
  void* ctx_ = nullptr;
  int fd_ = -1;
};

// A TCP socket from `source` to host:port, or -1.
int ConnectFrom(const std::string& source, int port, const std::string& host = "127.0.0.1");
// Sends one MBAP frame (transaction `txn`, unit 1) holding `pdu`.
bool SendPdu(int fd, const std::vector<uint8_t>& pdu, uint16_t txn = 1);
// Reads one MBAP frame within `timeout`; its PDU, or nullopt on timeout, EOF or a bad frame.
std::optional<std::vector<uint8_t>> ReceivePdu(int fd, std::chrono::milliseconds timeout,
                                               uint16_t* txn = nullptr);
// True when the peer has closed `fd` (EOF or reset) within `timeout`.
bool ClosedByPeer(int fd, std::chrono::milliseconds timeout);

// mbpoll's exit status and its stdout+stderr.
struct ProcessResult {
  int exit_code = -1;
  std::string output;
};
// Runs IMPASTO_MBPOLL with `args` (already shell-quoted where needed); nullopt without mbpoll.
std::optional<ProcessResult> RunMbpoll(const std::string& args);

// Plays the daemon's loop: every `period` it takes PollRequests() and completes each with
// verdict(request).  Joined by the destructor.
class FakeDaemonLoop {
 public:
  FakeDaemonLoop(ModbusPanel& panel, std::function<PanelResult(const PanelRequest&)> verdict,
                 std::chrono::milliseconds period = std::chrono::milliseconds(5));
  ~FakeDaemonLoop();
  std::vector<PanelRequest> seen() const;

 private:
  ModbusPanel& panel_;
  std::function<PanelResult(const PanelRequest&)> verdict_;
  std::chrono::milliseconds period_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mu_;
  std::vector<PanelRequest> seen_;
  std::thread thread_;
};

}  // namespace impasto::io::testing
