// Raw-socket helpers for the integration tests: connect, send a frame, read frames back.
#pragma once

#include <sys/socket.h>
#include <sys/un.h>
#include <poll.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <string>
#include <vector>

#include "protocol/frame.h"
#include "protocol/messages.h"

namespace impasto::fw_test {

inline int ConnectUnix(const std::string& path) {
  int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path.c_str());
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

inline int ListenUnix(const std::string& path) {
  int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path.c_str());
  unlink(path.c_str());
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || listen(fd, 2) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

inline bool SendFrame(int fd, uint16_t seq, uint8_t id, const uint8_t* p, size_t n) {
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t len = impasto_frame_encode(seq, id, p, n, buf, sizeof buf);
  // MSG_NOSIGNAL: a peer that has closed gives false here, not a SIGPIPE that kills the test.
  return send(fd, buf, len, MSG_NOSIGNAL) == static_cast<ssize_t>(len);
}

// Reads frames until one with `seq` arrives (events are skipped) or the timeout passes.
inline bool ReadReply(int fd, impasto_deframer* d, uint16_t seq, impasto_frame* out,
                      std::chrono::milliseconds timeout = std::chrono::milliseconds(2000)) {
  auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 20) <= 0) continue;
    uint8_t buf[256];
    ssize_t n = read(fd, buf, sizeof buf);
    if (n <= 0) return false;
    for (ssize_t i = 0; i < n; ++i) {
      impasto_frame f;
      if (impasto_deframer_push(d, buf[i], &f) == IMPASTO_DEFRAME_OK && f.seq == seq) {
        *out = f;
        // Bytes after the reply in this read are dropped: callers send one command at a time.
        return true;
      }
    }
  }
  return false;
}

}  // namespace impasto::fw_test
