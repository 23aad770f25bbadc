// Port strings and transports: parse errors name the offending text; a unix socket pair
// carries bytes both ways and a closed peer is reported as an error, not as silence; a
// serial port (a pty here) has one opener at a time; a TCP connect gives up after its
// timeout.  Everything runs on this machine: ptys, loopback, unix sockets.
#include "rig/transport.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>
#include <vector>

namespace impasto::rig {
namespace {

TEST(ParsePort, AcceptsTheThreeForms) {
  auto s = ParsePort("/dev/serial/by-id/usb-Impasto_Lamp_0001-if00");
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->kind, PortKind::kSerial);
  auto u = ParsePort("unix:/tmp/x.sock");
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->path, "/tmp/x.sock");
  auto t = ParsePort("tcp:localhost:5555");
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->host, "localhost");
  EXPECT_EQ(t->tcp_port, 5555);
}

TEST(ParsePort, RejectsMalformedStringsNamingThem) {
  for (const char* bad : {"", "ttyACM0", "unix:", "tcp:host", "tcp:host:0", "tcp:host:99999",
                          "tcp::12", "tcp:h:12x"}) {
    auto r = ParsePort(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().where, bad);
  }
}

TEST(Transport, UnixSocketCarriesBytesAndReportsClose) {
  std::string path = (std::filesystem::temp_directory_path() /
                      ("impasto_rig_t_" + std::to_string(getpid()) + ".sock")).string();
  int srv = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path.c_str());
  unlink(path.c_str());
  ASSERT_EQ(bind(srv, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  ASSERT_EQ(listen(srv, 1), 0);
  auto t = OpenTransport(*ParsePort("unix:" + path));
  ASSERT_TRUE(t.ok()) << t.error().ToString();
  int peer = accept(srv, nullptr, nullptr);
  ASSERT_GE(peer, 0);
  const uint8_t hello[3] = {1, 2, 0};
  ASSERT_TRUE((*t)->Write(hello, 3).ok());
  uint8_t got[8];
  ASSERT_EQ(read(peer, got, sizeof got), 3);
  ASSERT_EQ(write(peer, "\x07", 1), 1);
  auto n = (*t)->Read(got, sizeof got, std::chrono::milliseconds(1000));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 1u);
  EXPECT_EQ(got[0], 7);
  // Nothing to read: returns 0 after the timeout (50 ms).
  n = (*t)->Read(got, sizeof got, std::chrono::milliseconds(50));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 0u);
  close(peer);
  n = (*t)->Read(got, sizeof got, std::chrono::milliseconds(1000));
  EXPECT_FALSE(n.ok());
  close(srv);
  unlink(path.c_str());
}

TEST(Transport, MissingDeviceAndSocketAreClearErrors) {
  auto s = OpenTransport(*ParsePort("/dev/impasto-no-such-tty"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().where, "/dev/impasto-no-such-tty");
  EXPECT_NE(s.error().message.find("no such serial device"), std::string::npos)
      << s.error().message;
  auto u = OpenTransport(*ParsePort("unix:/nonexistent/impasto.sock"));
  ASSERT_FALSE(u.ok());
  EXPECT_EQ(u.error().where, "unix:/nonexistent/impasto.sock");
  EXPECT_NE(u.error().message.find("no controller socket at /nonexistent/impasto.sock"),
            std::string::npos) << u.error().message;
  EXPECT_NE(u.error().message.find("impasto-fw-sim"), std::string::npos);
}

TEST(Transport, UnixSocketFileWithNoListenerSaysNothingListens) {
  std::string path = (std::filesystem::temp_directory_path() /
                      ("impasto_rig_stale_" + std::to_string(getpid()) + ".sock")).string();
  int srv = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path.c_str());
  unlink(path.c_str());
  ASSERT_EQ(bind(srv, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  close(srv);  // the file stays, as when a simulator is killed
  auto u = OpenTransport(*ParsePort("unix:" + path));
  ASSERT_FALSE(u.ok());
  EXPECT_EQ(u.error().where, "unix:" + path);
  EXPECT_NE(u.error().message.find("nothing is listening on " + path), std::string::npos)
      << u.error().message;
  unlink(path.c_str());
}

// A pty pair stands in for a USB serial port: the slave (/dev/pts/N) takes termios, flock
// and TIOCEXCL like /dev/ttyACM0.  The master stays open for the pair's lifetime.
class Pty {
 public:
  Pty() {
    master_ = posix_openpt(O_RDWR | O_NOCTTY);
    if (master_ >= 0 && grantpt(master_) == 0 && unlockpt(master_) == 0) {
      slave_path_ = ptsname(master_);
    }
  }
  ~Pty() { CloseMaster(); }
  bool ok() const { return !slave_path_.empty(); }
  const std::string& slave() const { return slave_path_; }
  // A second fd on the slave, as another program would have.
  int OpenSlave() const { return open(slave_path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK); }
  // The controller goes away: the slave's reads see a hang-up.
  void CloseMaster() {
    if (master_ >= 0) close(master_);
    master_ = -1;
  }

 private:
  int master_ = -1;
  std::string slave_path_;
};

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(Transport, SerialPortHasOneOpenerUntilItIsClosed) {
  Pty pty;
  ASSERT_TRUE(pty.ok());
  auto first = OpenTransport(*ParsePort(pty.slave()));
  ASSERT_TRUE(first.ok()) << first.error().ToString();
  auto second = OpenTransport(*ParsePort(pty.slave()));
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.error().where, pty.slave());
  EXPECT_TRUE(Contains(second.error().message, "in use")) << second.error().message;
  first->reset();  // the first holder exits
  auto third = OpenTransport(*ParsePort(pty.slave()));
  EXPECT_TRUE(third.ok()) << third.error().ToString();
}

// Root bypasses TIOCEXCL at open(2), so the flag is read back (TIOCGEXCL) rather than
// relying on an EBUSY this test, often run as root, would not see.  A pty keeps the flag
// after its last slave fd closes; the transport must clear it, or a non-root reopen fails.
TEST(Transport, SerialPortSetsExclusiveModeAndClearsItOnClose) {
  Pty pty;
  ASSERT_TRUE(pty.ok());
  int probe = pty.OpenSlave();
  ASSERT_GE(probe, 0);
  int excl = -1;
  ASSERT_EQ(ioctl(probe, TIOCGEXCL, &excl), 0);
  EXPECT_EQ(excl, 0);
  {
    auto t = OpenTransport(*ParsePort(pty.slave()));
    ASSERT_TRUE(t.ok()) << t.error().ToString();
    ASSERT_EQ(ioctl(probe, TIOCGEXCL, &excl), 0);
    EXPECT_EQ(excl, 1);
  }
  ASSERT_EQ(ioctl(probe, TIOCGEXCL, &excl), 0);
  EXPECT_EQ(excl, 0);
  close(probe);
}

// Another process holds the lock (a child here, as impastod would): the refusal names the
// holder's pid from /proc/locks and leaves the holder's line settings as they were.
TEST(Transport, SerialPortLockedByAnotherProcessIsRefusedNamingItAndUntouched) {
  Pty pty;
  ASSERT_TRUE(pty.ok());
  int probe = pty.OpenSlave();
  ASSERT_GE(probe, 0);
  termios tio{};
  ASSERT_EQ(tcgetattr(probe, &tio), 0);
  cfsetispeed(&tio, B9600);
  cfsetospeed(&tio, B9600);
  ASSERT_EQ(tcsetattr(probe, TCSANOW, &tio), 0);
  int ready[2], go[2];
  ASSERT_EQ(pipe(ready), 0);
  ASSERT_EQ(pipe(go), 0);
  pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    int fd = pty.OpenSlave();
    char c = fd >= 0 && flock(fd, LOCK_EX | LOCK_NB) == 0 ? 'y' : 'n';
    [[maybe_unused]] ssize_t n = write(ready[1], &c, 1);
    n = read(go[0], &c, 1);  // hold the lock until the parent has tried
    _exit(0);
  }
  char c = 0;
  ASSERT_EQ(read(ready[0], &c, 1), 1);
  ASSERT_EQ(c, 'y');
  auto t = OpenTransport(*ParsePort(pty.slave()));  // asks for 115200
  ASSERT_EQ(write(go[1], "x", 1), 1);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().where, pty.slave());
  EXPECT_TRUE(Contains(t.error().message, "in use by pid " + std::to_string(child)))
      << t.error().message;
  ASSERT_EQ(tcgetattr(probe, &tio), 0);
  EXPECT_EQ(cfgetospeed(&tio), static_cast<speed_t>(B9600));
  for (int fd : {ready[0], ready[1], go[0], go[1], probe}) close(fd);
}

// RigClient reopens the path while it still holds the dead transport; the dead one must not
// keep the lock, or the reconnect is refused as "in use" forever.
TEST(Transport, SerialPortLockIsReleasedWhenTheConnectionIsGone) {
  Pty pty;
  ASSERT_TRUE(pty.ok());
  int probe = pty.OpenSlave();
  ASSERT_GE(probe, 0);
  auto t = OpenTransport(*ParsePort(pty.slave()));
  ASSERT_TRUE(t.ok()) << t.error().ToString();
  EXPECT_NE(flock(probe, LOCK_EX | LOCK_NB), 0);  // held by the transport
  pty.CloseMaster();
  uint8_t buf[8];
  auto n = (*t)->Read(buf, sizeof buf, std::chrono::milliseconds(1000));
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(flock(probe, LOCK_EX | LOCK_NB), 0) << "the dead transport still holds the lock";
  close(probe);
}

// A loopback port that was bound and closed again: nothing listens there.
int ClosedLoopbackPort() {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    close(fd);
    return 0;
  }
  close(fd);
  return ntohs(a.sin_port);
}

TEST(Transport, TcpConnectToAClosedLoopbackPortFailsFastNamingIt) {
  int port = ClosedLoopbackPort();
  ASSERT_GT(port, 0);
  std::string where = "tcp:127.0.0.1:" + std::to_string(port);
  auto start = std::chrono::steady_clock::now();
  auto t = OpenTransport(*ParsePort(where));
  auto elapsed = std::chrono::steady_clock::now() - start;
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().where, where);
  EXPECT_EQ(t.error().code, ErrorCode::kIo);
  EXPECT_TRUE(Contains(t.error().message, "refused")) << t.error().message;
  EXPECT_LT(elapsed, std::chrono::milliseconds(500));  // a reset, not a wait for the timeout
}

// A listener with backlog 0 whose connections are never accepted: once its accept queue is
// full, Linux drops further SYNs (tcp_conn_request: "sk_acceptq_is_full"), so the next
// connect hangs, all on loopback.  `queued` keeps the connections that filled it.
int FullLoopbackListener(std::vector<int>* queued) {
  int srv = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  if (bind(srv, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || listen(srv, 0) != 0 ||
      getsockname(srv, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    close(srv);
    return -1;
  }
  queued->push_back(srv);
  for (int i = 0; i < 16; ++i) {
    int c = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
    queued->push_back(c);
    if (connect(c, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) continue;
    pollfd p{c, POLLOUT, 0};
    if (poll(&p, 1, 200) == 0) return ntohs(a.sin_port);  // this one hangs: full
  }
  return -1;
}

TEST(Transport, TcpConnectGivesUpAfterItsTimeout) {
  std::vector<int> fds;
  int port = FullLoopbackListener(&fds);
  if (port < 0) {
    for (int fd : fds) close(fd);
    GTEST_SKIP() << "could not fill a loopback listener's accept queue, so no connect hangs";
  }
  std::string where = "tcp:127.0.0.1:" + std::to_string(port);
  PortSpec spec = *ParsePort(where);
  EXPECT_EQ(spec.connect_timeout, std::chrono::milliseconds(2000));  // the default
  spec.connect_timeout = std::chrono::milliseconds(300);
  auto start = std::chrono::steady_clock::now();
  auto t = OpenTransport(spec);
  auto elapsed = std::chrono::steady_clock::now() - start;
  for (int fd : fds) close(fd);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().code, ErrorCode::kTimeout);
  EXPECT_EQ(t.error().where, where);
  EXPECT_TRUE(Contains(t.error().message, "no answer within 300 ms")) << t.error().message;
  // Not before the timeout; well before the kernel's first SYN retransmission (1 s).
  EXPECT_GE(elapsed, std::chrono::milliseconds(300));
  EXPECT_LT(elapsed, std::chrono::milliseconds(300 + 600));
}

}  // namespace
}  // namespace impasto::rig
