// The core against a mock board: link replies, each safety path, dose, duplicates.
// Timing bounds are the firmware's own constants (FW_HEARTBEAT_* and fw_max_on_ms).
#include "firmware/core/core.h"

#include <gtest/gtest.h>

#include "firmware/core/core_fixture.h"

namespace impasto::fw_test {
namespace {

TEST_F(CoreTest, BootSendsStartingWithTheResetCause) {
  auto frames = TakeFrames();
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].seq, 0);
  impasto_msg_starting m;
  ASSERT_TRUE(impasto_decode_starting(frames[0].payload, frames[0].payload_len, &m));
  EXPECT_EQ(m.reset_cause, IMPASTO_RESET_POWER_ON);
  EXPECT_EQ(m.event_seq, 0);
  EXPECT_EQ(Board().lamps, 0);
}

TEST_F(CoreTest, WatchdogResetLatchesUntilAnExplicitClear) {
  Reset();
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_WATCHDOG, Board().now_ticks);
  EXPECT_EQ(ShutdownEvent(TakeFrames()).reason, IMPASTO_SHUTDOWN_WATCHDOG_RESET);
  StartSession(&core_, &seq_);
  TakeFrames();
  EXPECT_EQ(NakReason(SetLamp(0, true)), IMPASTO_NAK_SHUT_DOWN);
  EXPECT_EQ(NakReason(Clear(0x12345678u)), IMPASTO_NAK_BAD_MAGIC);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(Clear().msg_id, IMPASTO_MSG_ACK);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_IDLE);
  // Clearing disarms: a heartbeat is needed before a lamp may light.
  EXPECT_EQ(NakReason(SetLamp(0, true)), IMPASTO_NAK_NOT_ARMED);
  Heartbeat();
  EXPECT_EQ(SetLamp(0, true).msg_id, IMPASTO_MSG_ACK);
  EXPECT_EQ(Board().lamps, 0x001);
}

TEST_F(CoreTest, CommandsBeforeAMatchingIdentifyAreRefused) {
  TakeFrames();
  EXPECT_EQ(NakReason(SetLamp(0, true)), IMPASTO_NAK_SCHEMA_MISMATCH);
  impasto_msg_identify wrong{IMPASTO_PROTOCOL_VERSION, impasto_schema_hash() ^ 1u, 9, 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  auto reply = Command(IMPASTO_MSG_IDENTIFY, p, impasto_encode_identify(&wrong, p, sizeof p));
  impasto_msg_identify_reply r;
  ASSERT_TRUE(impasto_decode_identify_reply(reply.payload, reply.payload_len, &r));
  EXPECT_EQ(r.schema_hash, impasto_schema_hash());
  EXPECT_EQ(r.lamp_count, 9);
  EXPECT_EQ(r.tick_hz, 1000000u);
  EXPECT_EQ(NakReason(Heartbeat()), IMPASTO_NAK_SCHEMA_MISMATCH);
  EXPECT_EQ(Board().lamps, 0);
}

TEST_F(CoreTest, HeartbeatLossWithALampOnShutsDownAfterFourPeriods) {
  StartSession(&core_, &seq_);
  ASSERT_EQ(SetLamp(4, true).msg_id, IMPASTO_MSG_ACK);
  EXPECT_EQ(Board().lamps, 0x010);
  const uint32_t limit_us = FW_HEARTBEAT_PERIOD_MS * FW_HEARTBEAT_MISSES * 1000u;  // 1 s
  Advance(&core_, limit_us - 1000);
  EXPECT_EQ(Board().lamps, 0x010);
  Advance(&core_, 2000);
  EXPECT_EQ(Board().lamps, 0);
  auto ev = ShutdownEvent(TakeFrames());
  EXPECT_EQ(ev.reason, IMPASTO_SHUTDOWN_HEARTBEAT_LOST);
  EXPECT_EQ(ev.lamp_mask_before, 0x010);
}

TEST_F(CoreTest, HeartbeatLossWhileDarkOnlyDisarms) {
  StartSession(&core_, &seq_);
  Advance(&core_, 1200000, 1000);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_IDLE);
  EXPECT_EQ(NakReason(SetLamp(0, true)), IMPASTO_NAK_NOT_ARMED);
}

TEST_F(CoreTest, DoorOpeningShutsDownAndBlocksTheClear) {
  StartSession(&core_, &seq_);
  ASSERT_EQ(SetLamp(8, true).msg_id, IMPASTO_MSG_ACK);
  TakeFrames();
  Board().door_open = true;
  Advance(&core_, 100);
  EXPECT_EQ(Board().lamps, 0);
  EXPECT_EQ(ShutdownEvent(TakeFrames()).reason, IMPASTO_SHUTDOWN_DOOR_OPEN);
  EXPECT_EQ(NakReason(Clear()), IMPASTO_NAK_DOOR_OPEN);
  Board().door_open = false;
  Advance(&core_, 100);
  EXPECT_EQ(Clear().msg_id, IMPASTO_MSG_ACK);
}

TEST_F(CoreTest, MaxOnTimeTripsAndTheDoseIsCounted) {
  StartSession(&core_, &seq_);
  ASSERT_EQ(SetLamp(3, true).msg_id, IMPASTO_MSG_ACK);
  const uint32_t max_us = fw_max_on_ms(3) * 1000u;
  for (uint32_t t = 0; t < max_us - 10000; t += 200000) {  // heartbeats keep the host alive
    Advance(&core_, 200000, 1000);
    Heartbeat();
  }
  EXPECT_EQ(Board().lamps, 0x008);
  TakeFrames();
  Advance(&core_, 20000, 1000);
  EXPECT_EQ(Board().lamps, 0);
  auto ev = ShutdownEvent(TakeFrames());
  EXPECT_EQ(ev.reason, IMPASTO_SHUTDOWN_MAX_ON_TIME);
  EXPECT_EQ(ev.detail, 3);
  // On from t=0 to the first poll past 20 s (1 ms polls): 20000 or 20001 ms.
  const uint32_t dose_ms = DoseMs(3);
  EXPECT_GE(dose_ms, 20000u);
  EXPECT_LE(dose_ms, 20001u);
}

// The dose is the on-time between the commands, whatever the poll rate: on at t, off at
// t + 102 ms with a single poll in between (a loaded host), one more poll 300 ms later.
TEST_F(CoreTest, DoseCountsTheOnTimeBetweenCommandsNotBetweenPolls) {
  StartSession(&core_, &seq_);
  Advance(&core_, 50000, 50000);  // last poll 50 ms before the lamp goes on
  Board().now_ticks += 50000;
  ASSERT_EQ(SetLamp(5, true).msg_id, IMPASTO_MSG_ACK);
  Advance(&core_, 60000, 60000);
  Board().now_ticks += 42000;
  ASSERT_EQ(SetLamp(5, false).msg_id, IMPASTO_MSG_ACK);
  Advance(&core_, 300000, 300000);
  // Exactly 60 + 42 = 102 ms (µs remainders carry; no rounding is involved here).  Charging
  // at polls instead gives 110 ms (the 50 ms before switch-on plus the 60 ms to the poll).
  EXPECT_EQ(DoseMs(5), 102u);
}

TEST_F(CoreTest, RetransmittedCommandIsAnsweredNotRerun) {
  StartSession(&core_, &seq_);
  TakeFrames();
  impasto_msg_set_lamp m{2, 1, 0};
  uint8_t p[8];
  size_t n = impasto_encode_set_lamp(&m, p, sizeof p);
  Send(&core_, seq_, IMPASTO_MSG_SET_LAMP, p, n);
  auto first = Board().tx;
  size_t writes = Board().lamp_writes.size();
  Board().tx.clear();
  Send(&core_, seq_, IMPASTO_MSG_SET_LAMP, p, n);
  EXPECT_EQ(Board().tx, first);  // byte-identical reply
  EXPECT_EQ(Board().lamp_writes.size(), writes);
}

TEST_F(CoreTest, BadInputGetsANakOrNothingAndNeverALamp) {
  StartSession(&core_, &seq_);
  TakeFrames();
  EXPECT_EQ(NakReason(SetLamp(9, true)), IMPASTO_NAK_BAD_LAMP);
  EXPECT_EQ(NakReason(Command(0x3A, nullptr, 0)), IMPASTO_NAK_UNKNOWN_ID);
  EXPECT_EQ(NakReason(Command(IMPASTO_MSG_ACK, nullptr, 0)), IMPASTO_NAK_UNKNOWN_ID);
  uint8_t two[2] = {1, 1};
  EXPECT_EQ(NakReason(Command(IMPASTO_MSG_SET_LAMP, two, 1)), IMPASTO_NAK_BAD_LENGTH);
  uint32_t x = 12345;
  for (int i = 0; i < 20000; ++i) {  // a deterministic LCG (Numerical Recipes constants)
    x = x * 1664525u + 1013904223u;
    uint8_t b = static_cast<uint8_t>(x >> 24);
    fw_core_rx(&core_, &b, 1, Board().now_ticks);
  }
  EXPECT_EQ(Board().lamps, 0);
  EXPECT_GT(core_.deframer.bad_frames, 0u);
}

TEST_F(CoreTest, NineStepSequenceEmitsNumberedEventsThenDone) {
  StartSession(&core_, &seq_);
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  for (uint8_t i = 0; i < 9; ++i) {
    impasto_msg_load_step s{i, static_cast<uint16_t>(1u << i), 5, 200, 20, 0};
    ASSERT_EQ(Command(IMPASTO_MSG_LOAD_STEP, p, impasto_encode_load_step(&s, p, sizeof p)).msg_id,
              IMPASTO_MSG_ACK);
  }
  impasto_msg_run_sequence run{9, 0};
  TakeFrames();
  ASSERT_EQ(Command(IMPASTO_MSG_RUN_SEQUENCE, p, impasto_encode_run_sequence(&run, p, sizeof p))
                .msg_id, IMPASTO_MSG_ACK);
  Board().ma_per_lamp = 6000;  // each lit lamp draws 6 A, a dark one nothing
  Advance(&core_, 300000, 100);  // 9 x (5 ms + 20 ms) = 225 ms < 300 ms
  auto frames = TakeFrames();
  int steps = 0;
  uint16_t last_seq = 0;
  for (const auto& f : frames) {
    if (f.msg_id == IMPASTO_MSG_STEP_DONE) {
      impasto_msg_step_done e;
      ASSERT_TRUE(impasto_decode_step_done(f.payload, f.payload_len, &e));
      EXPECT_EQ(e.step_index, steps);
      EXPECT_EQ(e.lamp_mask, 1u << steps);
      EXPECT_EQ(e.flags, IMPASTO_STEP_XSYNC_TIMEOUT);
      EXPECT_EQ(e.trigger_ticks - e.lamp_on_ticks, 5000u);  // settle 5 ms at 100 us polls
      if (steps > 0) {
        EXPECT_EQ(e.event_seq, last_seq + 1);
      }
      last_seq = e.event_seq;
      ++steps;
    }
  }
  EXPECT_EQ(steps, 9);
  ASSERT_FALSE(frames.empty());
  EXPECT_EQ(frames.back().msg_id, IMPASTO_MSG_SEQUENCE_DONE);
  EXPECT_EQ(Board().lamps, 0);
  // Each lamp went on once and off once: lamp writes alternate mask, 0.
  int ons = 0;
  for (uint16_t w : Board().lamp_writes) ons += w != 0;
  EXPECT_EQ(ons, 9);
}

}  // namespace
}  // namespace impasto::fw_test
