// The client against fake controllers that misbehave: another schema (refused), and a
// controller that surrounds every reply with garbage (survived, counted as bad frames).
#include <gtest/gtest.h>

#include <atomic>
#include <functional>
#include <thread>

#include "child_process.h"
#include "link_helpers.h"
#include "rig/rig_client.h"

namespace impasto::fw_test {

using test_support::ChildProcess;
using test_support::TempDir;
using test_support::WaitForPath;
namespace {

// Accepts one client and answers every command frame with respond(frame, fd).
class FakeController {
 public:
  FakeController(const std::string& path, std::function<void(const impasto_frame&, int)> respond)
      : respond_(std::move(respond)) {
    srv_ = ListenUnix(path);
    thread_ = std::thread([this] { Run(); });
  }
  ~FakeController() {
    stop_ = true;
    thread_.join();
    close(srv_);
  }

 private:
  void Run() {
    pollfd lp{srv_, POLLIN, 0};
    while (!stop_ && poll(&lp, 1, 20) <= 0) {
    }
    if (stop_) return;
    int fd = accept(srv_, nullptr, nullptr);
    impasto_deframer d;
    impasto_deframer_init(&d);
    while (!stop_) {
      pollfd p{fd, POLLIN, 0};
      if (poll(&p, 1, 20) <= 0) continue;
      uint8_t buf[128];
      ssize_t n = read(fd, buf, sizeof buf);
      if (n <= 0) break;
      for (ssize_t i = 0; i < n; ++i) {
        impasto_frame f;
        if (impasto_deframer_push(&d, buf[i], &f) == IMPASTO_DEFRAME_OK) respond_(f, fd);
      }
    }
    close(fd);
  }
  std::function<void(const impasto_frame&, int)> respond_;
  int srv_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

void ReplyIdentify(const impasto_frame& f, int fd, uint32_t hash) {
  impasto_msg_identify id{};
  impasto_decode_identify(f.payload, f.payload_len, &id);  // echo the session's nonce
  impasto_msg_identify_reply r{IMPASTO_PROTOCOL_VERSION, hash, 1000000, 1, 9, 32, 2,
                               id.session_nonce, 1, 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  SendFrame(fd, f.seq, IMPASTO_MSG_IDENTIFY_REPLY, p,
            impasto_encode_identify_reply(&r, p, sizeof p));
}

TEST(ClientFaults, RefusesAControllerBuiltFromAnotherSchema) {
  TempDir dir;
  std::string path = (dir.path() / "fake.sock").string();
  FakeController fake(path, [](const impasto_frame& f, int fd) {
    if (f.msg_id == IMPASTO_MSG_IDENTIFY) ReplyIdentify(f, fd, impasto_schema_hash() ^ 0x10u);
  });
  rig::RigOptions o;
  o.port = "unix:" + path;
  o.reconnect = false;
  auto c = rig::RigClient::Connect(o);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().code, ErrorCode::kProtocol);
  EXPECT_NE(c.error().message.find("refusing controller"), std::string::npos);
}

TEST(ClientFaults, SurvivesGarbageAroundEveryReply) {
  TempDir dir;
  std::string path = (dir.path() / "noisy.sock").string();
  uint32_t x = 99;
  FakeController fake(path, [&x](const impasto_frame& f, int fd) {
    std::vector<uint8_t> junk(300);
    for (auto& b : junk) {  // deterministic LCG (Numerical Recipes constants)
      x = x * 1664525u + 1013904223u;
      b = static_cast<uint8_t>(x >> 24);
    }
    junk.push_back(0);
    [[maybe_unused]] ssize_t w = send(fd, junk.data(), junk.size(), MSG_NOSIGNAL);
    uint8_t p[IMPASTO_MAX_PAYLOAD];
    if (f.msg_id == IMPASTO_MSG_IDENTIFY) {
      ReplyIdentify(f, fd, impasto_schema_hash());
    } else if (f.msg_id == IMPASTO_MSG_GET_STATUS) {
      impasto_msg_status s{};
      s.next_event_seq = 3;
      SendFrame(fd, f.seq, IMPASTO_MSG_STATUS, p, impasto_encode_status(&s, p, sizeof p));
    } else if (f.msg_id == IMPASTO_MSG_HEARTBEAT) {
      impasto_msg_clock clk{123, 0, 0};
      SendFrame(fd, f.seq, IMPASTO_MSG_CLOCK, p, impasto_encode_clock(&clk, p, sizeof p));
    } else {
      // An event with an unknown id and a reply of the wrong length: both must be dropped.
      SendFrame(fd, 0, 0x7E, nullptr, 0);
      SendFrame(fd, f.seq, IMPASTO_MSG_DOSE, p, 2);
      SendFrame(fd, f.seq, IMPASTO_MSG_ACK, nullptr, 0);
    }
  });
  rig::RigOptions o;
  o.port = "unix:" + path;
  o.reconnect = false;
  o.heartbeat = false;
  auto c = rig::RigClient::Connect(o);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  auto s = (*c)->GetStatus();
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->next_event_seq, 3);
  // GET_DOSE gets a DOSE of the wrong length first: a protocol error, not a crash.
  auto dose = (*c)->GetDose(0);
  ASSERT_FALSE(dose.ok());
  EXPECT_EQ(dose.error().code, ErrorCode::kProtocol);
  EXPECT_GT((*c)->Stats().bad_frames, 2u);
}

}  // namespace
}  // namespace impasto::fw_test
