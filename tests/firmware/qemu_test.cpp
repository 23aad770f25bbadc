// The real STM32F405 image under qemu-system-arm -M netduinoplus2, its USART1 on a unix
// socket chardev (server=on,wait=on: the CPU starts only once the client is connected, so
// the boot message is not lost), driven by the host client.  QEMU's GPIO and RCC are stubs
// reading 0: X-sync never comes (every step times out), the door reads closed, and lamp
// writes are checked in the `-d unimp` log.  Emulated time is only roughly right (about
// +-10 %), so the bounds below are generous and mostly about ordering.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>

#include "child_process.h"
#include "link_helpers.h"
#include "rig/rig_client.h"

// ASSERT that a Status/Result is ok, printing its error otherwise.
#define ASSERT_OK(expr)                                          \
  do {                                                           \
    auto status_ = (expr);                                       \
    ASSERT_TRUE(status_.ok()) << #expr << ": " << status_.error().ToString(); \
  } while (0)

namespace impasto::fw_test {

using test_support::ChildProcess;
using test_support::TempDir;
using test_support::WaitForPath;
namespace {

using rig::RigEvent;
using Kind = RigEvent::Kind;
using std::chrono::milliseconds;

std::optional<RigEvent> Next(rig::RigClient& c, Kind kind, milliseconds timeout) {
  auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    auto e = c.WaitEvent(milliseconds(20));
    if (e && e->kind == kind) return e;
  }
  return std::nullopt;
}

std::vector<rig::SequenceStep> NineSteps() {
  std::vector<rig::SequenceStep> steps;
  for (int i = 0; i < 9; ++i) steps.push_back({static_cast<uint16_t>(1u << i), 20, 500, 50});
  return steps;
}

// Runs the 9 steps and checks their events: order, numbering, the X-sync timeout, times.
void RunAndCheckNineSteps(rig::RigClient& c) {
  ASSERT_OK(c.LoadSequence(NineSteps()));
  auto t0 = std::chrono::steady_clock::now();
  ASSERT_OK(c.RunSequence(9));
  std::vector<impasto_msg_step_done> steps;
  for (int i = 0; i < 9; ++i) {
    auto e = Next(c, Kind::kStepDone, milliseconds(5000));
    ASSERT_TRUE(e) << "step " << i;
    steps.push_back(e->step);
  }
  auto done = Next(c, Kind::kSequenceDone, milliseconds(2000));
  ASSERT_TRUE(done);
  double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Nominal 9 x (20 + 50) ms = 0.63 s; +-10 % emulated time plus the link: 0.4 - 4 s.
  EXPECT_GT(wall_s, 0.4);
  EXPECT_LT(wall_s, 4.0);
  for (int i = 0; i < 9; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(steps[i].step_index, i);
    EXPECT_EQ(steps[i].lamp_mask, 1u << i);
    EXPECT_EQ(steps[i].flags & IMPASTO_STEP_XSYNC_TIMEOUT, IMPASTO_STEP_XSYNC_TIMEOUT);
    uint32_t settle = steps[i].trigger_ticks - steps[i].lamp_on_ticks;
    // Never early, in the firmware's own ticks.  Late by up to 80 ms: on a loaded host the
    // emulator's CPU thread is descheduled for tens of ms while its timer keeps real time.
    EXPECT_GE(settle, 20000u);
    EXPECT_LT(settle, 100000u);
    if (i > 0) {
      EXPECT_EQ(steps[i].event_seq, steps[i - 1].event_seq + 1);
      uint32_t exposure = steps[i].lamp_on_ticks - steps[i - 1].trigger_ticks;
      EXPECT_GE(exposure, 50000u);  // timed out after exposure_timeout_ms from the edge
      EXPECT_LT(exposure, 130000u);
    }
  }
}

// Starts the ELF with USART1 on `sock`; the CPU waits for the first connection.
void StartQemu(ChildProcess& qemu, const TempDir& dir, const std::string& sock,
               const std::filesystem::path& unimp_log) {
  std::vector<std::string> argv = {IMPASTO_QEMU_ARM, "-M", "netduinoplus2", "-display", "none",
                                   "-monitor", "none", "-kernel", IMPASTO_FW_ELF, "-chardev",
                                   "socket,id=usart1,path=" + sock + ",server=on,wait=on",
                                   "-serial", "chardev:usart1"};
  if (!unimp_log.empty()) {
    argv.insert(argv.end(), {"-d", "unimp", "-D", unimp_log.string()});
  }
  ASSERT_TRUE(qemu.Start(argv, dir.path() / "qemu.out"));
  ASSERT_TRUE(WaitForPath(sock, milliseconds(10000))) << "qemu did not open its socket";
}

TEST(Qemu, IdentifySequenceHeartbeatLossClearAndRunAgain) {
  if (!std::filesystem::exists(IMPASTO_FW_ELF)) GTEST_SKIP() << "no " << IMPASTO_FW_ELF;
  TempDir dir;
  std::string sock = (dir.path() / "usart1.sock").string();
  std::filesystem::path unimp_log = dir.path() / "unimp.log";
  ChildProcess qemu;
  StartQemu(qemu, dir, sock, unimp_log);
  if (HasFatalFailure()) return;
  rig::RigOptions o;
  o.port = "unix:" + sock;
  o.reconnect = false;
  // The socket file appears at bind(), a moment before QEMU listens: retry refused connects.
  auto client = rig::RigClient::Connect(o);
  for (int i = 0; i < 50 && !client.ok(); ++i) {
    std::this_thread::sleep_for(milliseconds(100));
    client = rig::RigClient::Connect(o);
  }
  ASSERT_TRUE(client.ok()) << client.error().ToString();
  rig::RigClient& c = **client;
  EXPECT_EQ(c.identity().board, IMPASTO_BOARD_STM32F405);
  EXPECT_EQ(c.identity().lamp_count, 9);
  auto boot = Next(c, Kind::kStarting, milliseconds(1000));
  ASSERT_TRUE(boot) << "no STARTING message at boot";
  EXPECT_EQ(boot->reset_cause, IMPASTO_RESET_UNKNOWN);  // the emulator's RCC_CSR reads 0
  // A reset nobody can name latches shutdown: a person must look before anything lights.
  auto latched = c.GetStatus();
  ASSERT_TRUE(latched.ok()) << latched.error().ToString();
  EXPECT_EQ(latched->state, IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(latched->shutdown_reason, IMPASTO_SHUTDOWN_UNKNOWN_RESET);
  EXPECT_EQ(latched->outputs & IMPASTO_OUTPUT_LAMP_POWER, 0);
  EXPECT_FALSE(c.SetLamp(0, true).ok());
  ASSERT_OK(c.ClearShutdown());
  ASSERT_OK(c.Heartbeat());
  auto armed = c.GetStatus();
  ASSERT_TRUE(armed.ok()) << armed.error().ToString();
  EXPECT_NE(armed->outputs & IMPASTO_OUTPUT_LAMP_POWER, 0);  // pulsed while armed

  RunAndCheckNineSteps(c);
  if (HasFatalFailure()) return;

  // Heartbeat loss with lamp 5 lit: the firmware must switch it off on its own.
  ASSERT_OK(c.Heartbeat());
  Status lit = c.SetLamp(5, true);
  ASSERT_TRUE(lit.ok()) << lit.error().ToString();
  auto t_lost = std::chrono::steady_clock::now();
  c.SetHeartbeat(false);
  auto shut = Next(c, Kind::kShutdown, milliseconds(5000));
  if (!shut) {
    auto st = c.GetStatus();
    FAIL() << "no SHUTDOWN after heartbeat loss; controller: "
           << (st.ok() ? rig::DescribeStatus(*st) : st.error().ToString());
  }
  double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_lost).count();
  EXPECT_GT(waited, 0.6);  // 1 s nominal (4 x 250 ms) with emulator slack
  EXPECT_LT(waited, 3.0);
  EXPECT_EQ(shut->shutdown.reason, IMPASTO_SHUTDOWN_HEARTBEAT_LOST);
  EXPECT_EQ(shut->shutdown.lamp_mask_before, 0x020);
  auto s = c.GetStatus();
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->state, IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(s->lamp_mask, 0);
  EXPECT_FALSE(c.RunSequence(9).ok());  // latched

  ASSERT_OK(c.ClearShutdown());
  c.SetHeartbeat(true);
  ASSERT_OK(c.Heartbeat());
  RunAndCheckNineSteps(c);
  rig::LinkStats stats = c.Stats();
  EXPECT_EQ(stats.timeouts, 0u);
  // The firmware's clock (TIM2, calibrated at boot when the RCC is silent) against the
  // host's, fitted from ~3 s of heartbeats: within the emulator's +-10 %.
  EXPECT_LT(std::abs(stats.clock_rate_ppm), 100000.0);
  std::printf("qemu link: %llu frames sent, %llu retransmits, rtt min %.2f ms srtt %.2f ms, "
              "MCU clock rate %+.0f ppm\n",
              static_cast<unsigned long long>(stats.frames_sent),
              static_cast<unsigned long long>(stats.retransmits), stats.min_rtt_ms,
              stats.srtt_ms, stats.clock_rate_ppm);
  client->reset();
  qemu.Stop();

  // The GPIO stub logs each BSRR write (GPIOE offset 0x18).  Every lamp must have been set
  // alone by the sequence, lamp 5 by SET_LAMP, and the last lamp write must be all-off.
  std::ifstream log(unimp_log);
  ASSERT_TRUE(log) << "no -d unimp log";
  std::set<unsigned> set_masks;
  unsigned last_lamp_write = 0;
  std::string line;
  while (std::getline(log, line)) {
    if (line.rfind("GPIOE: unimplemented device write", 0) != 0) continue;
    if (line.find("offset 0x018") == std::string::npos) continue;
    unsigned value = 0;
    size_t at = line.find("value 0x");
    if (at == std::string::npos || std::sscanf(line.c_str() + at, "value 0x%x", &value) != 1) {
      continue;
    }
    bool lamp_write = ((value >> 16) & 0x1FFu) != 0 || (value & 0x1FFu) != 0;
    if (!lamp_write) continue;  // a trigger-only write
    set_masks.insert(value & 0x1FFu);
    last_lamp_write = value;
  }
  for (unsigned i = 0; i < 9; ++i) EXPECT_TRUE(set_masks.count(1u << i)) << "lamp " << i;
  EXPECT_EQ(last_lamp_write, 0x01FF0000u);
}

TEST(Qemu, GarbageOnTheUsartGetsNoReplyAndLightsNothing) {
  if (!std::filesystem::exists(IMPASTO_FW_ELF)) GTEST_SKIP() << "no " << IMPASTO_FW_ELF;
  TempDir dir;
  std::string sock = (dir.path() / "usart1.sock").string();
  ChildProcess qemu;
  StartQemu(qemu, dir, sock, {});
  if (HasFatalFailure()) return;
  int fd = ConnectUnix(sock);
  for (int i = 0; i < 50 && fd < 0; ++i) {  // bound but not yet listening: retry
    std::this_thread::sleep_for(milliseconds(100));
    fd = ConnectUnix(sock);
  }
  ASSERT_GE(fd, 0);
  impasto_deframer d;
  impasto_deframer_init(&d);
  impasto_frame reply;
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_identify id{IMPASTO_PROTOCOL_VERSION, impasto_schema_hash(), 0x9E11u, 0};
  // Bytes sent before the firmware has enabled its USART are dropped by the emulated USART,
  // so, like the real client, retry until the controller answers.
  bool identified = false;
  for (int attempt = 0; attempt < 25 && !identified; ++attempt) {
    ASSERT_TRUE(SendFrame(fd, 1, IMPASTO_MSG_IDENTIFY, p,
                          impasto_encode_identify(&id, p, sizeof p)));
    identified = ReadReply(fd, &d, 1, &reply, milliseconds(200));
  }
  ASSERT_TRUE(identified) << "no IDENTIFY_REPLY in 5 s";
  impasto_msg_heartbeat hb{0, 0};
  ASSERT_TRUE(
      SendFrame(fd, 2, IMPASTO_MSG_HEARTBEAT, p, impasto_encode_heartbeat(&hb, p, sizeof p)));
  ASSERT_TRUE(ReadReply(fd, &d, 2, &reply));
  // The emulator's reset cause is unknown: latched at boot.  Clear it (seq 3) so the
  // commands below are judged on their own merits.
  impasto_msg_clear_shutdown clear{IMPASTO_CLEAR_MAGIC, 0};
  ASSERT_TRUE(SendFrame(fd, 3, IMPASTO_MSG_CLEAR_SHUTDOWN, p,
                        impasto_encode_clear_shutdown(&clear, p, sizeof p)));
  ASSERT_TRUE(ReadReply(fd, &d, 3, &reply));
  EXPECT_EQ(reply.msg_id, IMPASTO_MSG_ACK);
  // 1 kB of noise (4x the RX ring: the ISR must mask RXNEIE and the loop recover), then an
  // oversized frame, then commands with a bad lamp index and an absurd duration.  The
  // emulated USART takes one byte per emulator main-loop turn, slow on a loaded host: hence
  // the long reply timeouts.
  uint32_t x = 5;
  std::vector<uint8_t> junk(1024);
  for (auto& b : junk) {  // deterministic LCG (Numerical Recipes constants)
    x = x * 1664525u + 1013904223u;
    b = static_cast<uint8_t>(x >> 24);
  }
  junk.insert(junk.end(), 200, 0x41);
  junk.push_back(0);
  ASSERT_EQ(write(fd, junk.data(), junk.size()), static_cast<ssize_t>(junk.size()));
  impasto_msg_set_lamp bad_lamp{9, 1, 0};
  ASSERT_TRUE(SendFrame(fd, 4, IMPASTO_MSG_SET_LAMP, p,
                        impasto_encode_set_lamp(&bad_lamp, p, sizeof p)));
  ASSERT_TRUE(ReadReply(fd, &d, 4, &reply, milliseconds(15000)));
  EXPECT_EQ(reply.msg_id, IMPASTO_MSG_NAK);
  EXPECT_EQ(reply.payload[0], IMPASTO_NAK_BAD_LAMP);
  impasto_msg_load_step absurd{0, 1, 65000, 100, 100, 0};
  ASSERT_TRUE(SendFrame(fd, 5, IMPASTO_MSG_LOAD_STEP, p,
                        impasto_encode_load_step(&absurd, p, sizeof p)));
  ASSERT_TRUE(ReadReply(fd, &d, 5, &reply));
  EXPECT_EQ(reply.msg_id, IMPASTO_MSG_NAK);
  EXPECT_EQ(reply.payload[0], IMPASTO_NAK_BAD_DURATION);
  ASSERT_TRUE(SendFrame(fd, 6, IMPASTO_MSG_GET_STATUS, nullptr, 0));
  ASSERT_TRUE(ReadReply(fd, &d, 6, &reply));
  impasto_msg_status st;
  ASSERT_TRUE(impasto_decode_status(reply.payload, reply.payload_len, &st));
  EXPECT_EQ(st.lamp_mask, 0);
  EXPECT_NE(st.state, IMPASTO_STATE_SHUTDOWN);
  EXPECT_GT(st.rx_bad_frames, 5u);
  close(fd);
}

}  // namespace
}  // namespace impasto::fw_test
