#include "rig/transport.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/un.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace impasto::rig {
namespace {

Error Errno(const std::string& what, const std::string& where) {
  return MakeError(ErrorCode::kIo, what + ": " + std::strerror(errno), where);
}

// One fd plus a self-pipe so another thread can wake a blocked poll().  An `exclusive` fd is
// a serial port holding flock(LOCK_EX) and TIOCEXCL; both are given up when it closes or
// when its connection is found gone.
class FdTransport : public Transport {
 public:
  FdTransport(int fd, std::string description, bool exclusive = false)
      : fd_(fd), exclusive_(exclusive), description_(std::move(description)) {
    if (pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0) wake_[0] = wake_[1] = -1;
    struct stat st {};
    is_socket_ = ::fstat(fd_, &st) == 0 && S_ISSOCK(st.st_mode);
  }
  ~FdTransport() override {
    // close() drops the flock, but not TIOCEXCL: a pty keeps the flag on its tty after the
    // last slave closes, so a later (non-root) open would get EBUSY.
    ReleaseClaim();
    ::close(fd_);
    if (wake_[0] >= 0) ::close(wake_[0]);
    if (wake_[1] >= 0) ::close(wake_[1]);
  }
  Result<size_t> Read(uint8_t* buf, size_t cap, std::chrono::milliseconds timeout) override {
    pollfd fds[2] = {{fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
    int n = ::poll(fds, wake_[0] >= 0 ? 2 : 1, static_cast<int>(timeout.count()));
    if (n < 0) {
      if (errno == EINTR) return size_t{0};
      return Gone(Errno("poll failed", description_));
    }
    if (wake_[0] >= 0 && (fds[1].revents & POLLIN)) {
      char drain[16];
      while (::read(wake_[0], drain, sizeof drain) > 0) {
      }
    }
    if (n == 0 || (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) == 0) return size_t{0};
    ssize_t got = ::read(fd_, buf, cap);
    if (got < 0 && (errno == EINTR || errno == EAGAIN)) return size_t{0};
    if (got < 0) return Gone(Errno("read failed", description_));
    if (got == 0) {
      return Gone(MakeError(ErrorCode::kIo, "connection closed by the controller", description_));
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
  // The connection is gone: stop claiming the port.  RigClient reopens the same path while
  // it still holds this object, and that open must not be refused as "in use" by us.
  Error Gone(Error e) {
    ReleaseClaim();
    return e;
  }
  void ReleaseClaim() {
    if (!exclusive_.exchange(false)) return;
    ::ioctl(fd_, TIOCNXCL);  // fails with EIO once the tty is hung up; the flag died with it
    ::flock(fd_, LOCK_UN);
  }

  int fd_;
  int wake_[2] = {-1, -1};
  bool is_socket_ = false;  // send(MSG_NOSIGNAL) instead of write(2)
  std::atomic<bool> exclusive_;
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

// Who holds a flock on the file `st` describes, from /proc/locks, whose lines read
// "1: FLOCK  ADVISORY  WRITE 1234 00:1b:3 0 EOF" (pid, then device major:minor in hex and
// inode in decimal).  "pid 1234 (impastod)", "this process", or "" where the table does not
// say (no /proc, or a holder outside this pid namespace).
std::string FlockHolder(const struct stat& st) {
  std::ifstream locks("/proc/locks");
  std::string line;
  while (std::getline(locks, line)) {
    std::istringstream in(line);
    std::string id, type, mode, access, file;
    long pid = 0;
    // A blocked waiter's line has "->" where the type is; LOCK_NB openers never wait.
    if (!(in >> id >> type) || type != "FLOCK") continue;
    if (!(in >> mode >> access >> pid >> file)) continue;
    unsigned dev_major = 0, dev_minor = 0;
    unsigned long long inode = 0;
    if (std::sscanf(file.c_str(), "%x:%x:%llu", &dev_major, &dev_minor, &inode) != 3) continue;
    if (dev_major != major(st.st_dev) || dev_minor != minor(st.st_dev) || inode != st.st_ino) {
      continue;
    }
    if (pid <= 0) return "";
    if (pid == ::getpid()) return "this process";
    std::ifstream comm("/proc/" + std::to_string(pid) + "/comm");
    std::string name;
    std::getline(comm, name);
    return "pid " + std::to_string(pid) + (name.empty() ? "" : " (" + name + ")");
  }
  return "";
}

Error PortInUse(const std::string& path, const struct stat* st) {
  std::string who = st != nullptr ? FlockHolder(*st) : "";
  std::string message = "serial port is in use by ";
  if (who.empty()) {
    message += "another process: another impasto process (impastod or impasto rig) has it "
               "open, or a terminal program does; stop it first";
  } else if (who == "this process") {
    message += "this process: an earlier connection to it is still open";
  } else {
    message += who + ": only one program may drive the controller; stop that one first";
  }
  return MakeError(ErrorCode::kIo, message, path);
}

Result<std::unique_ptr<Transport>> OpenSerial(const PortSpec& spec) {
  int fd = ::open(spec.path.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) {
    if (errno == EBUSY) {  // the holder set TIOCEXCL (below) and we are not root
      struct stat st {};
      return PortInUse(spec.path, ::stat(spec.path.c_str(), &st) == 0 ? &st : nullptr);
    }
    if (errno == ENOENT) {
      return MakeError(ErrorCode::kNotFound,
                       "no such serial device (is the controller plugged in? see "
                       "/dev/serial/by-id/)", spec.path);
    }
    if (errno == EACCES) {
      return Errno("cannot open serial port (is the user in the dialout group?)", spec.path);
    }
    return Errno("cannot open serial port", spec.path);
  }
  // Two hosts on one controller keep each other's heartbeats alive, so neither notices the
  // other and the lamps stay armed: one opener only.  The lock comes before any termios call,
  // so a refused opener leaves the holder's baud rate and buffered bytes alone.  flock is the
  // guard every impasto process honours, root included; TIOCEXCL below also refuses openers
  // that do not flock (minicom, cat), but root (CAP_SYS_ADMIN) bypasses it.
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    if (errno == EWOULDBLOCK) {
      struct stat st {};
      Error e = PortInUse(spec.path, ::fstat(fd, &st) == 0 ? &st : nullptr);
      ::close(fd);
      return e;
    }
    Error e = Errno("cannot lock serial port", spec.path);
    ::close(fd);
    return e;
  }
  termios tio{};
  if (tcgetattr(fd, &tio) != 0) {
    Error e = Errno("not a terminal device", spec.path);
    ::close(fd);
    return e;
  }
  // From here the fd belongs to a transport, whose destructor clears TIOCEXCL again.  It
  // cannot fail on the terminal tcgetattr just accepted, and flock already guards.
  ::ioctl(fd, TIOCEXCL);
  auto transport = std::make_unique<FdTransport>(fd, spec.path, /*exclusive=*/true);
  cfmakeraw(&tio);  // no echo, no line discipline, 8 bits: the link is binary
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~(CRTSCTS | CSTOPB);
  speed_t speed = BaudConstant(spec.baud);
  if (speed == 0) {
    return MakeError(ErrorCode::kInvalidArgument, "unsupported baud rate " +
                     std::to_string(spec.baud), spec.path);
  }
  cfsetispeed(&tio, speed);
  cfsetospeed(&tio, speed);
  if (tcsetattr(fd, TCSANOW, &tio) != 0) return Errno("cannot configure serial port", spec.path);
  tcflush(fd, TCIOFLUSH);  // drop bytes left from before we opened it
  return std::unique_ptr<Transport>(std::move(transport));
}

Result<std::unique_ptr<Transport>> OpenUnix(const PortSpec& spec) {
  // No lock here: the listening side (the simulator) decides how many clients it takes.
  std::string where = "unix:" + spec.path;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (spec.path.size() >= sizeof addr.sun_path) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "unix socket path too long (at most " +
                         std::to_string(sizeof addr.sun_path - 1) + " bytes)", where);
  }
  std::memcpy(addr.sun_path, spec.path.c_str(), spec.path.size() + 1);
  int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Errno("socket failed", where);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    int err = errno;
    ::close(fd);
    if (err == ENOENT) {
      return MakeError(ErrorCode::kNotFound, "cannot connect: no controller socket at " +
                       spec.path + " (is impasto-fw-sim running?)", where);
    }
    if (err == ECONNREFUSED) {
      return MakeError(ErrorCode::kIo, "cannot connect: nothing is listening on " + spec.path +
                       " (left by a controller that exited? is impasto-fw-sim running?)",
                       where);
    }
    errno = err;
    return Errno("cannot connect", where);
  }
  return std::unique_ptr<Transport>(new FdTransport(fd, where));
}

constexpr int kPastDeadline = -1;  // ConnectWithin's own timeout, apart from the kernel's

// connect(2) on a non-blocking socket bounded by `timeout` (none when <= 0): it answers
// EINPROGRESS, poll waits for writability and SO_ERROR says how the handshake ended.
// Returns 0, an errno value, or kPastDeadline.
int ConnectWithin(int fd, const addrinfo& ai, std::chrono::milliseconds timeout) {
  if (::connect(fd, ai.ai_addr, ai.ai_addrlen) == 0) return 0;
  if (errno != EINPROGRESS) return errno;
  auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    int wait_ms = -1;
    if (timeout.count() > 0) {
      auto left = std::chrono::ceil<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return kPastDeadline;
      wait_ms = static_cast<int>(left.count());
    }
    pollfd p{fd, POLLOUT, 0};
    int n = ::poll(&p, 1, wait_ms);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return errno;
    if (n == 0) return kPastDeadline;
    int err = 0;
    socklen_t err_len = sizeof err;
    if (::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &err_len) != 0) return errno;
    return err;
  }
}

std::string NumericAddress(const addrinfo& ai) {
  char host[NI_MAXHOST] = "?";
  ::getnameinfo(ai.ai_addr, ai.ai_addrlen, host, sizeof host, nullptr, 0, NI_NUMERICHOST);
  return host;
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
  std::string no_answer = "no answer within " + std::to_string(spec.connect_timeout.count()) +
                          " ms (is the controller's host up and on this network?)";
  std::vector<std::string> failures;  // one per address tried, "ADDRESS: why"
  int timeouts = 0;
  int fd = -1;
  for (addrinfo* ai = res; ai != nullptr; ai = ai->ai_next) {
    // Left non-blocking after the connect: Read polls before it reads and Write polls on
    // EAGAIN, as for the serial port, which is opened O_NONBLOCK too.
    fd = ::socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK,
                  ai->ai_protocol);
    if (fd < 0) {
      failures.push_back(NumericAddress(*ai) + ": socket failed: " + std::strerror(errno));
      continue;
    }
    int err = ConnectWithin(fd, *ai, spec.connect_timeout);
    if (err == 0) break;
    timeouts += err == kPastDeadline;
    failures.push_back(NumericAddress(*ai) + ": " +
                       (err == kPastDeadline ? no_answer : std::strerror(err)));
    ::close(fd);
    fd = -1;
  }
  ::freeaddrinfo(res);
  if (fd < 0) {
    std::string message = "cannot connect: ";
    if (failures.empty()) {
      message += "the host has no address";
    } else if (failures.size() == 1) {
      message += failures[0].substr(failures[0].find(": ") + 2);  // the address is `where`
    } else {
      for (size_t i = 0; i < failures.size(); ++i) message += (i ? "; " : "") + failures[i];
    }
    bool all_timed_out = timeouts > 0 && timeouts == static_cast<int>(failures.size());
    return MakeError(all_timed_out ? ErrorCode::kTimeout : ErrorCode::kIo, message, where);
  }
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
