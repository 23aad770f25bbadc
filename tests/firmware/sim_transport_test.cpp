// The client's other transports against impasto-fw-sim: TCP on loopback and the serial
// path (termios) through the simulator's pty; and a reconnect after the controller's
// process is replaced.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <thread>

#include "child_process.h"
#include "rig/rig_client.h"

namespace impasto::fw_test {

using test_support::ChildProcess;
using test_support::TempDir;
using test_support::WaitForPath;
namespace {

using std::chrono::milliseconds;

// The first line of `log` starting with `prefix`, minus the prefix ("" after the timeout).
std::string WaitForLine(const std::filesystem::path& log, const std::string& prefix) {
  for (int i = 0; i < 300; ++i) {
    std::ifstream in(log);
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind(prefix, 0) == 0) return line.substr(prefix.size());
    }
    std::this_thread::sleep_for(milliseconds(10));
  }
  return "";
}

void IdentifyAndLight(const std::string& port) {
  rig::RigOptions o;
  o.port = port;
  auto c = rig::RigClient::Connect(o);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ((*c)->identity().board, IMPASTO_BOARD_POSIX);
  ASSERT_TRUE((*c)->SetLamp(7, true).ok());
  auto s = (*c)->GetStatus();
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->lamp_mask, 1u << 7);
  ASSERT_TRUE((*c)->SetLamp(7, false).ok());
  EXPECT_GT((*c)->Stats().min_rtt_ms, 0.0);
}

TEST(SimTransport, TcpLoopback) {
  TempDir dir;
  ChildProcess sim;
  ASSERT_TRUE(sim.Start({IMPASTO_FW_SIM, "--link", "tcp:0"}, dir.path() / "sim.log"));
  std::string addr = WaitForLine(dir.path() / "sim.log", "tcp ");
  ASSERT_FALSE(addr.empty()) << "sim printed no port";
  IdentifyAndLight("tcp:" + addr);
}

TEST(SimTransport, SerialPathThroughThePty) {
  TempDir dir;
  ChildProcess sim;
  ASSERT_TRUE(sim.Start({IMPASTO_FW_SIM, "--link", "pty"}, dir.path() / "sim.log"));
  std::string tty = WaitForLine(dir.path() / "sim.log", "pty ");
  ASSERT_FALSE(tty.empty()) << "sim printed no pty";
  IdentifyAndLight(tty);
}

TEST(SimTransport, ClientReconnectsAndReidentifiesAfterTheControllerRestarts) {
  TempDir dir;
  std::string link = (dir.path() / "link.sock").string();
  auto sim = std::make_unique<ChildProcess>();
  ASSERT_TRUE(sim->Start({IMPASTO_FW_SIM, "--link", "unix:" + link}));
  ASSERT_TRUE(WaitForPath(link, milliseconds(3000)));
  rig::RigOptions o;
  o.port = "unix:" + link;
  auto c = rig::RigClient::Connect(o);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  sim->Stop();  // the controller goes away (unplugged, power cycled)
  sim = std::make_unique<ChildProcess>();
  ASSERT_TRUE(sim->Start({IMPASTO_FW_SIM, "--link", "unix:" + link}));
  bool disconnected = false, reconnected = false;
  for (int i = 0; i < 100 && !reconnected; ++i) {
    auto e = (*c)->WaitEvent(milliseconds(50));
    if (!e) continue;
    disconnected |= e->kind == rig::RigEvent::Kind::kDisconnected;
    reconnected |= e->kind == rig::RigEvent::Kind::kReconnected;
  }
  EXPECT_TRUE(disconnected);
  ASSERT_TRUE(reconnected);
  // The next command re-identifies first (a new controller refuses everything before it).
  ASSERT_TRUE((*c)->Heartbeat().ok());
  ASSERT_TRUE((*c)->SetLamp(1, true).ok());
  ASSERT_TRUE((*c)->SetLamp(1, false).ok());
  EXPECT_EQ((*c)->Stats().reconnects, 1u);
}

}  // namespace
}  // namespace impasto::fw_test
