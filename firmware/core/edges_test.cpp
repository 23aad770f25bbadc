// The controller's rules at their edges: the cases that `./booth mutate` (tests/mutate/)
// showed no other test would notice if the rule were written slightly wrong.  Each test
// names the bug it guards against.
#include <gtest/gtest.h>

#include "firmware/core/core_fixture.h"

namespace impasto::fw_test {
namespace {

class EdgesTest : public CoreTest {
 protected:
  void SetUp() override {
    CoreTest::SetUp();
    StartSession(&core_, &seq_);
    TakeFrames();
  }
  int Count(const std::vector<impasto_frame>& frames, uint8_t id) {
    int n = 0;
    for (const auto& f : frames) n += f.msg_id == id;
    return n;
  }
};

// Bug: the stuck-lamp threshold compared against a larger value.  A lamp stuck at a tenth of
// its power (600 mA, just over the 500 mA threshold) is still a lamp on the painting.
TEST_F(EdgesTest, CurrentJustAboveTheStuckThresholdLatches) {
  Board().current_ma = FW_STUCK_MA + 100;
  Advance(&core_, FW_STUCK_DEBOUNCE_US + 5000, 1000);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_LAMP_STUCK_ON);
}

// Bug: the debounce never restarts, so short blips far apart add up to a latch on a good
// booth.  Three 15 ms blips (each shorter than the 20 ms debounce), 100 ms apart: no latch.
TEST_F(EdgesTest, SeparateBlipsShorterThanTheDebounceNeverAddUp) {
  for (int i = 0; i < 3; ++i) {
    Board().current_ma = FW_LAMP_NOMINAL_MA;
    Advance(&core_, 15000, 1000);
    Board().current_ma = 0;
    Advance(&core_, 100000, 1000);
  }
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_IDLE);
}

// Bug: only a lit lamp counts as activity for the door rule.  A sequence waiting dark for a
// lamp's rest is about to light it: the door opening then must latch, not let the step run.
TEST_F(EdgesTest, DoorOpenedWhileASequenceWaitsDarkLatches) {
  ASSERT_EQ(SetDoseLimit(0, FW_DOSE_WINDOW_CEILING_MS, IMPASTO_MAX_ON_MS, 2000).msg_id,
            IMPASTO_MSG_ACK);
  Board().ma_per_lamp = FW_LAMP_NOMINAL_MA;
  ASSERT_EQ(SetLamp(0, true).msg_id, IMPASTO_MSG_ACK);
  Live(10000);
  ASSERT_EQ(SetLamp(0, false).msg_id, IMPASTO_MSG_ACK);
  // Lamp 0 rests 2 s; the step waits dark for it.
  ASSERT_EQ(LoadAndRun({0x001}, 10, 500).msg_id, IMPASTO_MSG_ACK);
  Live(100000);
  ASSERT_EQ(Board().lamps, 0);
  ASSERT_TRUE(fw_seq_running(&core_.seq));
  Board().door_open = true;
  Live(5000);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_DOOR_OPEN);
  Board().door_open = false;
  Live(3000000);  // past the rest: nothing lights after the latch
  EXPECT_EQ(Board().lamps, 0);
}

// Bug: a second fault overwrites the latch.  The first reason is what a person must read in
// the morning, and the host is told once.
TEST_F(EdgesTest, ASecondFaultKeepsTheFirstReasonAndSendsNoSecondEvent) {
  fw_core_shutdown(&core_, IMPASTO_SHUTDOWN_LAMP_STUCK_ON, 62, Board().now_ticks);
  fw_core_shutdown(&core_, IMPASTO_SHUTDOWN_HEARTBEAT_LOST, 0, Board().now_ticks + 10);
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_LAMP_STUCK_ON);
  EXPECT_EQ(core_.shutdown_detail, 62);
  EXPECT_EQ(Count(TakeFrames(), IMPASTO_MSG_SHUTDOWN), 1);
}

// Bug: a command stamped before the last poll (the receive path read the clock, then a
// poll ran first) makes the dose accounting wrap to ~71 minutes and empties the budget.
TEST_F(EdgesTest, ACommandStampedBeforeTheLastPollAddsNoDose) {
  ASSERT_EQ(SetLamp(0, true).msg_id, IMPASTO_MSG_ACK);
  Live(50000);
  const uint32_t before_ms = Dose(0).window_ms;
  Board().now_ticks -= 500;  // the next command carries a time 0.5 ms in the past
  ASSERT_EQ(SetLamp(1, true).msg_id, IMPASTO_MSG_ACK);
  Board().now_ticks += 500;
  Live(10000);
  const uint32_t after_ms = Dose(0).window_ms;
  EXPECT_GE(after_ms, before_ms);
  EXPECT_LE(after_ms, before_ms + 12) << "10 ms of light, not a wrapped clock";
  EXPECT_NE(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
}

// Bug: the per-switch-on timer restarts whenever any lamp changes.  Lamp 0 on for longer
// than its limit while lamp 1 is switched every 0.5 s must still be cut at lamp 0's limit.
TEST_F(EdgesTest, MaxOnTimeCountsFromTheLampsOwnSwitchOn) {
  ASSERT_EQ(SetDoseLimit(0, FW_DOSE_WINDOW_CEILING_MS, 2000, FW_MIN_OFF_FLOOR_MS).msg_id,
            IMPASTO_MSG_ACK);
  ASSERT_EQ(SetLamp(0, true).msg_id, IMPASTO_MSG_ACK);
  bool on = false;
  for (int i = 0; i < 8 && fw_core_state(&core_) != IMPASTO_STATE_SHUTDOWN; ++i) {
    Live(500000);
    on = !on;
    SetLamp(1, on);
  }
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_MAX_ON_TIME);
  EXPECT_EQ(core_.shutdown_detail, 0);
}

// Bug: after a reset every lamp counts as rested.  A lamp lit when a reset hit was on a
// moment ago: the restored state makes it rest its minimum off-time before relighting.
TEST_F(EdgesTest, ALampLitAtAResetRestsBeforeItRelights) {
  ASSERT_EQ(SetLamp(3, true).msg_id, IMPASTO_MSG_ACK);
  Live(100000);
  Reset(/*wipe_persist=*/false);
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_PIN, Board().now_ticks);
  seq_ = 1;
  StartSession(&core_, &seq_);
  TakeFrames();
  ASSERT_TRUE(core_.dose.restored);
  EXPECT_EQ(NakReason(SetLamp(3, true)), IMPASTO_NAK_LAMP_RESTING);
  Live(FW_MIN_OFF_FLOOR_MS * 1000u + 10000u);
  EXPECT_EQ(SetLamp(3, true).msg_id, IMPASTO_MSG_ACK);
}

// Bug: the rolling window never forgets.  An hour (the window) after 100 ms of light the
// window is empty again, while the lifetime total keeps it.
TEST_F(EdgesTest, TheRollingWindowForgetsLightOlderThanTheWindow) {
  ASSERT_EQ(SetLamp(5, true).msg_id, IMPASTO_MSG_ACK);
  Live(100000);
  ASSERT_EQ(SetLamp(5, false).msg_id, IMPASTO_MSG_ACK);
  ASSERT_GE(Dose(5).window_ms, 99u);
  Live(static_cast<uint64_t>(FW_DOSE_WINDOW_S + FW_DOSE_BUCKET_S) * 1000000u, 100000);
  const impasto_msg_dose d = Dose(5);
  EXPECT_EQ(d.window_ms, 0u);
  EXPECT_GE(d.dose_ms, 99u);
}

// Bug: a sequence started over a manually lit lamp (the manual lamp would then burn
// outside any step's accounting).
TEST_F(EdgesTest, ASequenceIsRefusedWhileALampIsLitByHand) {
  ASSERT_EQ(SetLamp(2, true).msg_id, IMPASTO_MSG_ACK);
  EXPECT_EQ(NakReason(LoadAndRun({0x001}, 10, 100)), IMPASTO_NAK_BUSY);
  EXPECT_EQ(Board().lamps, 0x004);
}

// Bug: an X-sync edge stamped before the trigger (a late release of the previous frame,
// contact bounce) counted as this exposure's.  With no edge after the trigger the step must
// report an X-sync timeout.
TEST_F(EdgesTest, AnXsyncEdgeFromBeforeTheTriggerIsNotThisExposures) {
  Board().ma_per_lamp = FW_LAMP_NOMINAL_MA;
  ASSERT_EQ(LoadAndRun({0x001}, 10, 50).msg_id, IMPASTO_MSG_ACK);
  const int rises = Board().trigger_rises;
  uint32_t trigger_at = 0;
  for (int i = 0; i < 100 && Board().trigger_rises == rises; ++i) {
    Live(1000);
    trigger_at = Board().now_ticks;
  }
  ASSERT_GT(Board().trigger_rises, rises);
  // Both edges of a closure that happened before the trigger rose, reported only now.
  Board().edges.push_back({trigger_at - 3000, true});
  Board().edges.push_back({trigger_at - 1000, false});
  impasto_msg_step_done e{};
  bool done = false;
  for (int i = 0; i < 200 && !done; ++i) {
    Live(1000);
    for (const auto& f : TakeFrames()) {
      if (f.msg_id == IMPASTO_MSG_STEP_DONE) {
        done = impasto_decode_step_done(f.payload, f.payload_len, &e);
      }
    }
  }
  ASSERT_TRUE(done);
  EXPECT_EQ(e.flags & IMPASTO_STEP_XSYNC_FAULTS, IMPASTO_STEP_XSYNC_TIMEOUT);
  EXPECT_EQ(e.xsync_ticks, 0u);
}

}  // namespace
}  // namespace impasto::fw_test

namespace impasto::fw_test {
namespace {

class LinkEdgesTest : public CoreTest {};

// Bug: a late frame gets whatever reply sits in its seq's cache slot, even one for another
// command.  A retransmit must be the same command as the one that ran at that seq.
TEST_F(LinkEdgesTest, ALateFrameOfAnotherCommandAtAnOldSeqIsStaleNotAnsweredFromCache) {
  StartSession(&core_, &seq_);
  TakeFrames();
  const uint16_t ran = seq_;
  ASSERT_EQ(SetLamp(1, true).msg_id, IMPASTO_MSG_ACK);
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_get_dose q{1, 0};
  auto frames = SendAt(ran, IMPASTO_MSG_GET_DOSE, p, impasto_encode_get_dose(&q, p, sizeof p));
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].seq, ran);
  EXPECT_EQ(NakReason(frames[0]), IMPASTO_NAK_STALE);
}

// Bug: a heartbeat ahead of a gap arms the controller before its turn.  Only a heartbeat
// that runs in order arms; one ahead of a gap proves liveness of an armed host, nothing more.
TEST_F(LinkEdgesTest, AHeartbeatAheadOfAGapDoesNotArm) {
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_identify id{IMPASTO_PROTOCOL_VERSION, impasto_schema_hash(), 0x77u, 0};
  Send(&core_, seq_, IMPASTO_MSG_IDENTIFY, p, impasto_encode_identify(&id, p, sizeof p));
  seq_ = impasto_next_seq(seq_);
  TakeFrames();
  impasto_msg_heartbeat hb{1, 0};
  SendAt(impasto_next_seq(seq_), IMPASTO_MSG_HEARTBEAT, p, impasto_encode_heartbeat(&hb, p, sizeof p));
  Advance(&core_, 2000, 1000);
  EXPECT_FALSE(Board().lamp_power);
  EXPECT_EQ(NakReason(SetLamp(0, true)), IMPASTO_NAK_NOT_ARMED);
  EXPECT_EQ(Board().lamps, 0);
}

}  // namespace
}  // namespace impasto::fw_test
