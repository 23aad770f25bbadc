// Port strings and transports: parse errors name the offending text; a unix socket pair
// carries bytes both ways and a closed peer is reported as an error, not as silence.
#include "rig/transport.h"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <filesystem>
#include <thread>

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
  auto u = OpenTransport(*ParsePort("unix:/nonexistent/impasto.sock"));
  ASSERT_FALSE(u.ok());
  EXPECT_NE(u.error().message.find("cannot connect"), std::string::npos);
}

}  // namespace
}  // namespace impasto::rig
