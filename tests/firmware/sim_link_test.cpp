// The link under stress against impasto-fw-sim: a proxy that drops frames both ways (the
// client must retransmit, the firmware must not run a command twice, and the client must
// see the lost events as a gap), and garbage bytes.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <thread>

#include "child_process.h"
#include "link_helpers.h"
#include "rig/rig_client.h"

namespace impasto::fw_test {

using test_support::ChildProcess;
using test_support::TempDir;
using test_support::WaitForPath;
namespace {

using std::chrono::milliseconds;

// Forwards client <-> sim, dropping every `drop_every`-th whole frame in each direction.
class LossyProxy {
 public:
  LossyProxy(const std::string& listen_path, const std::string& target, int drop_every)
      : target_(target), drop_every_(drop_every) {
    listen_fd_ = ListenUnix(listen_path);
    thread_ = std::thread([this] { Run(); });
  }
  ~LossyProxy() {
    stop_ = true;
    thread_.join();
    close(listen_fd_);
  }
  int dropped() const { return dropped_.load(); }

 private:
  struct Dir {
    int from, to;
    std::vector<uint8_t> pending;
    int frames = 0;
  };
  void Pump(Dir& d) {
    uint8_t buf[256];
    ssize_t n = read(d.from, buf, sizeof buf);
    if (n <= 0) {
      stop_ = true;
      return;
    }
    for (ssize_t i = 0; i < n; ++i) {
      d.pending.push_back(buf[i]);
      if (buf[i] != 0) continue;
      if (++d.frames % drop_every_ == 0) {
        dropped_++;
      } else if (write(d.to, d.pending.data(), d.pending.size()) < 0) {
        stop_ = true;
      }
      d.pending.clear();
    }
  }
  void Run() {
    pollfd lp{listen_fd_, POLLIN, 0};
    while (!stop_ && poll(&lp, 1, 20) <= 0) {
    }
    if (stop_) return;
    int client = accept(listen_fd_, nullptr, nullptr);
    int sim = ConnectUnix(target_);
    Dir up{client, sim, {}, 0}, down{sim, client, {}, 0};
    while (!stop_) {
      pollfd fds[2] = {{client, POLLIN, 0}, {sim, POLLIN, 0}};
      if (poll(fds, 2, 20) <= 0) continue;
      if (fds[0].revents) Pump(up);
      if (fds[1].revents) Pump(down);
    }
    close(client);
    close(sim);
  }
  std::string target_;
  int drop_every_;
  int listen_fd_ = -1;
  std::atomic<bool> stop_{false};
  std::atomic<int> dropped_{0};
  std::thread thread_;
};

class SimLinkTest : public ::testing::Test {
 protected:
  void SetUp() override {
    link_ = (dir_.path() / "link.sock").string();
    ASSERT_TRUE(sim_.Start({IMPASTO_FW_SIM, "--link", "unix:" + link_, "--control",
                            (dir_.path() / "ctl.sock").string()}));
    ASSERT_TRUE(WaitForPath(dir_.path() / "ctl.sock", milliseconds(3000)));
  }
  TempDir dir_;
  ChildProcess sim_;
  std::string link_;
};

TEST_F(SimLinkTest, LossyLinkIsRepairedAndLostEventsAreCounted) {
  std::string proxy_path = (dir_.path() / "proxy.sock").string();
  LossyProxy proxy(proxy_path, link_, /*drop_every=*/4);
  rig::RigOptions o;
  o.port = "unix:" + proxy_path;
  o.initial_rto = milliseconds(50);
  o.max_attempts = 8;  // 1/4 loss each way: 8 tries fail together with p ~ 0.44^8 < 1e-3
  o.heartbeat = false;
  auto c = rig::RigClient::Connect(o);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  ASSERT_TRUE((*c)->Heartbeat().ok());
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE((*c)->Heartbeat().ok());
    ASSERT_TRUE((*c)->SetLamp(i % 9, true).ok()) << i;
    ASSERT_TRUE((*c)->SetLamp(i % 9, false).ok()) << i;
  }
  auto s = (*c)->GetStatus();
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->lamp_mask, 0);
  // Events are not retransmitted: those the proxy drops must show up as counted gaps, so
  // received + missed covers every event number from the baseline to the last one seen.
  const uint16_t base = s->next_event_seq;
  std::vector<rig::SequenceStep> steps;
  for (int i = 0; i < 9; ++i) steps.push_back({static_cast<uint16_t>(1u << i), 2, 100, 5});
  ASSERT_TRUE((*c)->LoadSequence(steps).ok());
  int received = 0, missed = 0, last_seq = -1;
  for (int run = 0; run < 2; ++run) {
    ASSERT_TRUE((*c)->Heartbeat().ok());
    ASSERT_TRUE((*c)->RunSequence(run == 0 ? 9 : 1).ok());
    auto deadline = std::chrono::steady_clock::now() + milliseconds(800);
    while (std::chrono::steady_clock::now() < deadline) {
      auto e = (*c)->WaitEvent(milliseconds(20));
      if (!e) continue;
      if (e->kind == rig::RigEvent::Kind::kEventGap) {
        missed += e->missed;
      } else if (e->kind == rig::RigEvent::Kind::kStepDone ||
                 e->kind == rig::RigEvent::Kind::kSequenceDone) {
        ++received;
        last_seq = e->event_seq;
      }
    }
  }
  ASSERT_GE(last_seq, 0);
  EXPECT_EQ(received + missed, last_seq - base + 1);
  EXPECT_GT(missed, 0);  // 12 events, every 4th frame down the wire dropped
  rig::LinkStats st = (*c)->Stats();
  EXPECT_EQ(st.event_gaps, static_cast<uint64_t>(missed));
  EXPECT_GT(proxy.dropped(), 5);
  EXPECT_GT(st.retransmits, 0u);
  EXPECT_EQ(st.timeouts, 0u);
}

TEST_F(SimLinkTest, ConcurrentCallersShareTheWindow) {
  rig::RigOptions o;
  o.port = "unix:" + link_;
  o.window = 4;
  auto c = rig::RigClient::Connect(o);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  std::atomic<int> ok{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {  // 8 callers, 4 slots: half wait for a slot each time
    threads.emplace_back([&, t] {
      for (int i = 0; i < 25; ++i) {
        auto dose = (*c)->GetDose((t + i) % 9);
        if (dose.ok() && dose->lamp == (t + i) % 9) ok++;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(ok.load(), 200);  // every reply reached the caller that asked for it
  EXPECT_EQ((*c)->Stats().timeouts, 0u);
}

TEST_F(SimLinkTest, GarbageAndBadFramesNeverLightALamp) {
  int fd = ConnectUnix(link_);
  ASSERT_GE(fd, 0);
  impasto_deframer d;
  impasto_deframer_init(&d);
  impasto_frame reply;
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_identify id{IMPASTO_PROTOCOL_VERSION, impasto_schema_hash(), 0};
  ASSERT_TRUE(SendFrame(fd, 1, IMPASTO_MSG_IDENTIFY, p, impasto_encode_identify(&id, p, sizeof p)));
  ASSERT_TRUE(ReadReply(fd, &d, 1, &reply));
  impasto_msg_heartbeat hb{0, 0};
  ASSERT_TRUE(
      SendFrame(fd, 2, IMPASTO_MSG_HEARTBEAT, p, impasto_encode_heartbeat(&hb, p, sizeof p)));
  ASSERT_TRUE(ReadReply(fd, &d, 2, &reply));
  uint32_t x = 7;
  std::vector<uint8_t> junk(20000);
  for (auto& b : junk) {  // deterministic LCG (Numerical Recipes constants)
    x = x * 1664525u + 1013904223u;
    b = static_cast<uint8_t>(x >> 24);
  }
  junk.push_back(0);
  ASSERT_EQ(write(fd, junk.data(), junk.size()), static_cast<ssize_t>(junk.size()));
  std::vector<uint8_t> huge(300, 0x41);  // oversized, then the delimiter
  huge.push_back(0);
  ASSERT_EQ(write(fd, huge.data(), huge.size()), static_cast<ssize_t>(huge.size()));
  impasto_msg_set_lamp bad{9, 1, 0};
  ASSERT_TRUE(
      SendFrame(fd, 3, IMPASTO_MSG_SET_LAMP, p, impasto_encode_set_lamp(&bad, p, sizeof p)));
  ASSERT_TRUE(ReadReply(fd, &d, 3, &reply));
  EXPECT_EQ(reply.msg_id, IMPASTO_MSG_NAK);
  EXPECT_EQ(reply.payload[0], IMPASTO_NAK_BAD_LAMP);
  ASSERT_TRUE(SendFrame(fd, 4, IMPASTO_MSG_GET_STATUS, nullptr, 0));
  ASSERT_TRUE(ReadReply(fd, &d, 4, &reply));
  impasto_msg_status st;
  ASSERT_TRUE(impasto_decode_status(reply.payload, reply.payload_len, &st));
  EXPECT_EQ(st.lamp_mask, 0);
  EXPECT_GT(st.rx_bad_frames, 10u);
  close(fd);
}

}  // namespace
}  // namespace impasto::fw_test
