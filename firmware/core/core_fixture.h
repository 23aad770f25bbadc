// The core against the mock board: a fixture that speaks the protocol in order (each
// command at the session's next seq) and decodes what comes back.  Shared by the core's
// link, safety and behaviour tests.
#pragma once

#include <gtest/gtest.h>

#include <vector>

#include "firmware/core/core.h"
#include "firmware/core/mock_board.h"

namespace impasto::fw_test {

class CoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Reset();
    fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_POWER_ON, Board().now_ticks);
  }
  // Sends a command and returns the one reply the core must give it.
  impasto_frame Command(uint8_t msg_id, const uint8_t* p, size_t n) {
    uint16_t s = seq_;
    seq_ = impasto_next_seq(seq_);
    Send(&core_, s, msg_id, p, n);
    auto frames = TakeFrames();
    for (const auto& f : frames) {
      if (f.seq == s) return f;
    }
    ADD_FAILURE() << "no reply to command seq " << int(s);
    return impasto_frame{};
  }
  impasto_frame SetLamp(uint8_t lamp, bool on) {
    impasto_msg_set_lamp m{lamp, static_cast<uint8_t>(on), 0};
    uint8_t p[8];
    return Command(IMPASTO_MSG_SET_LAMP, p, impasto_encode_set_lamp(&m, p, sizeof p));
  }
  impasto_frame Heartbeat() {
    impasto_msg_heartbeat m{7, 0};
    uint8_t p[8];
    return Command(IMPASTO_MSG_HEARTBEAT, p, impasto_encode_heartbeat(&m, p, sizeof p));
  }
  impasto_frame Clear(uint32_t magic = IMPASTO_CLEAR_MAGIC) {
    impasto_msg_clear_shutdown m{magic, 0};
    uint8_t p[8];
    return Command(IMPASTO_MSG_CLEAR_SHUTDOWN, p, impasto_encode_clear_shutdown(&m, p, sizeof p));
  }
  // The controller's dose counter of `lamp`, in ms, through GET_DOSE.
  uint32_t DoseMs(uint8_t lamp) {
    impasto_msg_get_dose q{lamp, 0};
    uint8_t p[8];
    auto reply = Command(IMPASTO_MSG_GET_DOSE, p, impasto_encode_get_dose(&q, p, sizeof p));
    impasto_msg_dose d{};
    EXPECT_TRUE(impasto_decode_dose(reply.payload, reply.payload_len, &d));
    return d.dose_ms;
  }
  static uint8_t NakReason(const impasto_frame& f) {
    EXPECT_EQ(f.msg_id, IMPASTO_MSG_NAK);
    return f.payload[0];
  }
  // The SHUTDOWN event among `frames`, decoded; fails the test when there is none.
  static impasto_msg_shutdown ShutdownEvent(const std::vector<impasto_frame>& frames) {
    impasto_msg_shutdown m{};
    for (const auto& f : frames) {
      if (f.msg_id == IMPASTO_MSG_SHUTDOWN) {
        EXPECT_TRUE(impasto_decode_shutdown(f.payload, f.payload_len, &m));
        return m;
      }
    }
    ADD_FAILURE() << "no SHUTDOWN event";
    return m;
  }
  // Sends a command at an explicit seq (the session's order is the test's business) and
  // returns every frame that came back.
  std::vector<impasto_frame> SendAt(uint16_t seq, uint8_t msg_id, const uint8_t* p, size_t n) {
    Send(&core_, seq, msg_id, p, n);
    return TakeFrames();
  }
  impasto_frame SetDoseLimit(uint8_t lamp, uint32_t window_ms, uint32_t max_on_ms,
                             uint32_t min_off_ms) {
    impasto_msg_set_dose_limit m{lamp, window_ms, max_on_ms, min_off_ms, 0};
    uint8_t p[IMPASTO_MAX_PAYLOAD];
    return Command(IMPASTO_MSG_SET_DOSE_LIMIT, p, impasto_encode_set_dose_limit(&m, p, sizeof p));
  }
  impasto_msg_dose Dose(uint8_t lamp) {
    impasto_msg_get_dose q{lamp, 0};
    uint8_t p[8];
    auto reply = Command(IMPASTO_MSG_GET_DOSE, p, impasto_encode_get_dose(&q, p, sizeof p));
    impasto_msg_dose d{};
    EXPECT_TRUE(impasto_decode_dose(reply.payload, reply.payload_len, &d));
    return d;
  }
  impasto_msg_status Status() {
    auto reply = Command(IMPASTO_MSG_GET_STATUS, nullptr, 0);
    impasto_msg_status m{};
    EXPECT_TRUE(impasto_decode_status(reply.payload, reply.payload_len, &m));
    return m;
  }
  // Loads `steps` (lamp masks) with the given timing and runs them; returns the RUN reply.
  impasto_frame LoadAndRun(const std::vector<uint16_t>& masks, uint16_t settle_ms,
                           uint16_t timeout_ms) {
    uint8_t p[IMPASTO_MAX_PAYLOAD];
    for (size_t i = 0; i < masks.size(); ++i) {
      impasto_msg_load_step s{static_cast<uint8_t>(i), masks[i], settle_ms, 200, timeout_ms, 0};
      impasto_frame r = Command(IMPASTO_MSG_LOAD_STEP, p, impasto_encode_load_step(&s, p, sizeof p));
      EXPECT_EQ(r.msg_id, IMPASTO_MSG_ACK) << "LOAD_STEP " << i;
    }
    impasto_msg_run_sequence run{static_cast<uint8_t>(masks.size()), 0};
    return Command(IMPASTO_MSG_RUN_SEQUENCE, p, impasto_encode_run_sequence(&run, p, sizeof p));
  }
  // Advances `total_us` with a heartbeat every 200 ms so the host stays alive.
  void Live(uint64_t total_us, uint32_t step_us = 1000) {
    uint64_t since_hb = 0;
    for (uint64_t t = 0; t < total_us; t += step_us) {
      Board().now_ticks += step_us;
      fw_core_poll(&core_, Board().now_ticks);
      since_hb += step_us;
      if (since_hb >= 200000) {
        Heartbeat();
        since_hb = 0;
      }
    }
  }
  fw_core core_;
  uint16_t seq_ = 1;
};

}  // namespace impasto::fw_test


