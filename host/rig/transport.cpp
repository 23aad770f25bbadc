#include "rig/transport.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace impasto::rig {
namespace {

Error Errno(const std::string& what, const std::string& where) {
  return MakeError(ErrorCode::kIo, what + ": " + std::strerror(errno), where);
}

// One fd plus a self-pipe so another thread can wake a blocked poll().
class FdTransport : public Transport {
 public:
  FdTransport(int fd, std::string description) : fd_(fd), description_(std::move(description)) {
    if (pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0) wake_[0] = wake_[1] = -1;
    struct stat st {};
    is_socket_ = ::fstat(fd_, &st) == 0 && S_ISSOCK(st.st_mode);
  }
  ~FdTransport() override {
    ::close(fd_);
    if (wake_[0] >= 0) ::close(wake_[0]);
    if (wake_[1] >= 0) ::close(wake_[1]);
  }
  Result<size_t> Read(uint8_t* buf, size_t cap, std::chrono::milliseconds timeout) override {
    pollfd fds[2] = {{fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
    int n = ::poll(fds, wake_[0] >= 0 ? 2 : 1, static_cast<int>(timeout.count()));
    if (n < 0) {
      if (errno == EINTR) return size_t{0};
      return Errno("poll failed", description_);
    }
    if (wake_[0] >= 0 && (fds[1].revents & POLLIN)) {
      char drain[16];
      while (::read(wake_[0], drain, sizeof drain) > 0) {
      }
    }
    if (n == 0 || (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) == 0) return size_t{0};
    ssize_t got = ::read(fd_, buf, cap);
    if (got < 0 && (errno == EINTR || errno == EAGAIN)) return size_t{0};
    if (got < 0) return Errno("read failed", description_);
    if (got == 0) {
      return MakeError(ErrorCode::kIo, "connection closed by the controller", description_);
    }
    return static_cast<size_t>(got);
  }
  Status Write(const uint8_t* data, size_t len) override {
    size_t off = 0;
    while (off < len) {
      // A socket whose peer has gone must give EPIPE, not SIGPIPE: a library may not kill
      // its process (the CLI, a test) because a controller went away.
      ssize_t n = is_socket_ ? ::send(fd_, data + off, len - off, MSG_NOSIGNAL)
                             : ::write(fd_, data + off, len - off);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno == EAGAIN) {
        pollfd p{fd_, POLLOUT, 0};
        if (::poll(&p, 1, 1000) <= 0) {
          return MakeError(ErrorCode::kTimeout, "write blocked for 1 s", description_);
        }
        continue;
      }
      if (n < 0) return Errno("write failed", description_);
      off += static_cast<size_t>(n);
    }
    return OkStatus();
  }
  void Interrupt() override {
    if (wake_[1] >= 0) {
      char c = 1;
      [[maybe_unused]] ssize_t n = ::write(wake_[1], &c, 1);
    }
  }
  std::string Describe() const override { return description_; }

 private:
  int fd_;
  int wake_[2] = {-1, -1};
  bool is_socket_ = false;  // send(MSG_NOSIGNAL) instead of write(2)
  std::string description_;
};

speed_t BaudConstant(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 921600: return B921600;
    default: return 0;
  }
}

Result<std::unique_ptr<Transport>> OpenSerial(const PortSpec& spec) {
  int fd = ::open(spec.path.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return Errno("cannot open serial port", spec.path);
  termios tio{};
  if (tcgetattr(fd, &tio) != 0) {
    Error e = Errno("not a terminal device", spec.path);
    ::close(fd);
    return e;
  }
  cfmakeraw(&tio);  // no echo, no line discipline, 8 bits: the link is binary
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~(CRTSCTS | CSTOPB);
  speed_t speed = BaudConstant(spec.baud);
  if (speed == 0) {
    ::close(fd);
    return MakeError(ErrorCode::kInvalidArgument, "unsupported baud rate " +
                     std::to_string(spec.baud), spec.path);
  }
  cfsetispeed(&tio, speed);
  cfsetospeed(&tio, speed);
  if (tcsetattr(fd, TCSANOW, &tio) != 0) {
    Error e = Errno("cannot configure serial port", spec.path);
    ::close(fd);
    return e;
  }
  tcflush(fd, TCIOFLUSH);  // drop bytes left from before we opened it
  return std::unique_ptr<Transport>(new FdTransport(fd, spec.path));
}

Result<std::unique_ptr<Transport>> OpenUnix(const PortSpec& spec) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (spec.path.size() >= sizeof addr.sun_path) {
    return MakeError(ErrorCode::kInvalidArgument, "unix socket path too long", spec.path);
  }
  std::memcpy(addr.sun_path, spec.path.c_str(), spec.path.size() + 1);
  int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Errno("socket failed", spec.path);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    Error e = Errno("cannot connect", "unix:" + spec.path);
    ::close(fd);
    return e;
  }
  return std::unique_ptr<Transport>(new FdTransport(fd, "unix:" + spec.path));
}

Result<std::unique_ptr<Transport>> OpenTcp(const PortSpec& spec) {
  std::string where = "tcp:" + spec.host + ":" + std::to_string(spec.tcp_port);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  int rc = ::getaddrinfo(spec.host.c_str(), std::to_string(spec.tcp_port).c_str(), &hints, &res);
  if (rc != 0) return MakeError(ErrorCode::kIo, std::string("cannot resolve host: ") +
                                gai_strerror(rc), where);
  int fd = -1;
  for (addrinfo* ai = res; ai != nullptr; ai = ai->ai_next) {
    fd = ::socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC, ai->ai_protocol);
    if (fd < 0) continue;
    if (::connect(fd, ai->ai_addr, ai->ai_addrlen) == 0) break;
    ::close(fd);
    fd = -1;
  }
  ::freeaddrinfo(res);
  if (fd < 0) return Errno("cannot connect", where);
  int one = 1;  // small frames: send each at once
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return std::unique_ptr<Transport>(new FdTransport(fd, where));
}

}  // namespace

Result<PortSpec> ParsePort(const std::string& text) {
  PortSpec spec;
  if (text.rfind("unix:", 0) == 0) {
    spec.kind = PortKind::kUnix;
    spec.path = text.substr(5);
    if (spec.path.empty()) return MakeError(ErrorCode::kInvalidArgument, "empty socket path", text);
    return spec;
  }
  if (text.rfind("tcp:", 0) == 0) {
    spec.kind = PortKind::kTcp;
    std::string rest = text.substr(4);
    size_t colon = rest.rfind(':');
    if (colon == std::string::npos || colon == 0) {
      return MakeError(ErrorCode::kInvalidArgument, "expected tcp:HOST:PORT", text);
    }
    spec.host = rest.substr(0, colon);
    std::string port = rest.substr(colon + 1);
    char* end = nullptr;
    long p = std::strtol(port.c_str(), &end, 10);
    if (port.empty() || *end != '\0' || p <= 0 || p > 65535) {
      return MakeError(ErrorCode::kInvalidArgument, "TCP port must be 1-65535", text);
    }
    spec.tcp_port = static_cast<int>(p);
    return spec;
  }
  if (text.empty() || text[0] != '/') {
    return MakeError(ErrorCode::kInvalidArgument,
                     "expected a device path (/dev/...), unix:PATH or tcp:HOST:PORT", text);
  }
  spec.kind = PortKind::kSerial;
  spec.path = text;
  return spec;
}

Result<std::unique_ptr<Transport>> OpenTransport(const PortSpec& spec) {
  switch (spec.kind) {
    case PortKind::kSerial: return OpenSerial(spec);
    case PortKind::kUnix: return OpenUnix(spec);
    case PortKind::kTcp: return OpenTcp(spec);
  }
  return MakeError(ErrorCode::kInternal, "unknown port kind");
}

}  // namespace impasto::rig
