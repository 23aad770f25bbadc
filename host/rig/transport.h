// Byte transports to a lamp controller: a serial port, a unix socket or a TCP socket.  An
// interface because there are three real implementations; everything above it is shared.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "common/result.h"

namespace impasto::rig {

class Transport {
 public:
  virtual ~Transport() = default;
  // Reads what is available within `timeout` (0 bytes on timeout); an error when the
  // connection is gone (EOF, device unplugged).
  virtual Result<size_t> Read(uint8_t* buf, size_t cap, std::chrono::milliseconds timeout) = 0;
  virtual Status Write(const uint8_t* data, size_t len) = 0;
  // Wakes a blocked Read from another thread (it returns 0 bytes).
  virtual void Interrupt() = 0;
  virtual std::string Describe() const = 0;
};

enum class PortKind { kSerial, kUnix, kTcp };

struct PortSpec {
  PortKind kind = PortKind::kSerial;
  std::string path;  // device (kSerial) or socket path (kUnix)
  std::string host;  // kTcp
  int tcp_port = 0;
  int baud = 115200;
  // kTcp: how long each resolved address may take to answer the handshake; zero or less
  // waits as long as the kernel does (about two minutes for a host that never answers).
  std::chrono::milliseconds connect_timeout{2000};
};

// "/dev/ttyACM0", "/dev/serial/by-id/..." (any path: a serial device), "unix:PATH",
// "tcp:HOST:PORT".
Result<PortSpec> ParsePort(const std::string& text);

// A serial port is held exclusively (flock, and TIOCEXCL for programs that do not flock)
// until the transport is destroyed or finds its connection gone: a second opener, in this
// process or another, gets an "in use" error naming the port and, where /proc says, the
// holder.  Every error's `where` is the port ("/dev/...", "unix:PATH", "tcp:HOST:PORT").
Result<std::unique_ptr<Transport>> OpenTransport(const PortSpec& spec);

}  // namespace impasto::rig
