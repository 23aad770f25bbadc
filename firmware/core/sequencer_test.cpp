// The sequencer's pure step function: every transition at its exact tick (the closed form
// is the step's own fields: settle_ms*1000, trigger_pulse_us, exposure_timeout_ms*1000).
#include "firmware/core/sequencer.h"

#include <gtest/gtest.h>

namespace {

impasto_msg_load_step Step(uint8_t index, uint16_t mask, uint16_t settle_ms, uint32_t pulse_us,
                           uint16_t timeout_ms) {
  return impasto_msg_load_step{index, mask, settle_ms, pulse_us, timeout_ms, 0};
}

class SequencerTest : public ::testing::Test {
 protected:
  void SetUp() override { fw_seq_init(&s_); }
  // One call at `now` with the contact at level `xsync`: a change of level since the last
  // call arrives as an edge stamped `now` (what the board's interrupt would record).
  fw_seq_outputs StepAt(uint32_t now, bool xsync = false, uint16_t ma = 6000, bool ready = true) {
    fw_seq_inputs in{};
    in.xsync = xsync;
    in.lamp_current_ma = ma;
    in.lamps_ready = ready;
    if (xsync != level_) {
      in.edges[0].ticks = now;
      in.edges[0].closed = xsync;
      in.edge_count = 1;
      level_ = xsync;
    }
    fw_seq_outputs out;
    fw_seq_step(&s_, &in, now, &out);
    return out;
  }
  fw_sequencer s_;
  bool level_ = false;
  uint8_t detail_ = 0;
};

TEST_F(SequencerTest, LoadRejectsEachBadFieldAndNamesIt) {
  auto m = Step(0, 1u << 9, 10, 100, 100);
  EXPECT_EQ(fw_seq_load(&s_, &m, &detail_), IMPASTO_NAK_BAD_LAMP);
  EXPECT_EQ(detail_, 9);
  m = Step(32, 1, 10, 100, 100);
  EXPECT_EQ(fw_seq_load(&s_, &m, &detail_), IMPASTO_NAK_BAD_STEP);
  m = Step(0, 1, FW_MAX_SETTLE_MS + 1, 100, 100);
  EXPECT_EQ(fw_seq_load(&s_, &m, &detail_), IMPASTO_NAK_BAD_DURATION);
  EXPECT_EQ(detail_, 1);
  m = Step(0, 1, 10, 0, 100);
  EXPECT_EQ(fw_seq_load(&s_, &m, &detail_), IMPASTO_NAK_BAD_DURATION);
  EXPECT_EQ(detail_, 2);
  m = Step(0, 1, 10, 100, 0);
  EXPECT_EQ(fw_seq_load(&s_, &m, &detail_), IMPASTO_NAK_BAD_DURATION);
  EXPECT_EQ(detail_, 3);
  // 10 s settle + 10 s window = the 20 s on-time limit: would always trip it.
  m = Step(0, 1, 10000, 100, 10000);
  EXPECT_EQ(fw_seq_load(&s_, &m, &detail_), IMPASTO_NAK_BAD_DURATION);
  EXPECT_EQ(detail_, 4);
  EXPECT_EQ(s_.loaded, 0u);
}

TEST_F(SequencerTest, StartNeedsEveryStepLoaded) {
  auto m = Step(0, 1, 10, 100, 100);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  EXPECT_EQ(fw_seq_start(&s_, 2, 0), IMPASTO_NAK_BAD_STEP);
  EXPECT_EQ(fw_seq_start(&s_, 0, 0), IMPASTO_NAK_BAD_STEP);
  EXPECT_EQ(fw_seq_start(&s_, 1, 0), 0);
  EXPECT_EQ(fw_seq_start(&s_, 1, 0), IMPASTO_NAK_BUSY);
  EXPECT_EQ(fw_seq_load(&s_, &m, &detail_), IMPASTO_NAK_BUSY);
}

TEST_F(SequencerTest, TransitionsHappenAtTheirExactTicks) {
  auto m = Step(0, 0x010, 10, 500, 100);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  const uint32_t t0 = 0xFFFFF000u;  // across the 32-bit wrap on purpose
  ASSERT_EQ(fw_seq_start(&s_, 1, t0), 0);
  auto out = StepAt(t0);
  EXPECT_EQ(out.lamp_mask, 0x010);
  EXPECT_FALSE(out.trigger);
  EXPECT_EQ(StepAt(t0 + 9999).trigger, false);  // settle 10 ms = 10000 ticks
  EXPECT_EQ(s_.state, IMPASTO_STATE_SETTLING);
  out = StepAt(t0 + 10000);
  EXPECT_TRUE(out.trigger);
  EXPECT_EQ(s_.state, IMPASTO_STATE_TRIGGERING);
  EXPECT_TRUE(StepAt(t0 + 10499).trigger);  // pulse 500 us
  out = StepAt(t0 + 10500);
  EXPECT_FALSE(out.trigger);
  EXPECT_EQ(out.lamp_mask, 0x010);
  EXPECT_EQ(s_.state, IMPASTO_STATE_EXPOSING);
  out = StepAt(t0 + 12000, /*xsync=*/true, 6100);  // shutter open
  EXPECT_FALSE(out.step_done);
  EXPECT_EQ(out.lamp_mask, 0x010);
  out = StepAt(t0 + 45000, /*xsync=*/false, 6100);  // shutter closed: the release edge
  EXPECT_FALSE(out.step_done);
  EXPECT_EQ(out.lamp_mask, 0x010);  // the lamp outlasts the shutter by the margin
  EXPECT_FALSE(StepAt(t0 + 45000 + FW_XSYNC_RELEASE_MARGIN_US - 1).step_done);
  out = StepAt(t0 + 45000 + FW_XSYNC_RELEASE_MARGIN_US);
  ASSERT_TRUE(out.step_done);
  EXPECT_TRUE(out.sequence_done);
  EXPECT_EQ(out.lamp_mask, 0);
  EXPECT_EQ(out.event.lamp_on_ticks, t0);
  EXPECT_EQ(out.event.trigger_ticks, t0 + 10000);
  EXPECT_EQ(out.event.xsync_ticks, t0 + 12000);
  EXPECT_EQ(out.event.xsync_release_ticks, t0 + 45000);
  EXPECT_EQ(out.event.lamp_off_ticks, t0 + 45000 + FW_XSYNC_RELEASE_MARGIN_US);
  EXPECT_EQ(out.event.lamp_current_ma, 6000);  // sampled at the trigger edge, not later
  EXPECT_EQ(out.event.flags, 0);
  EXPECT_EQ(s_.state, IMPASTO_STATE_IDLE);
}

TEST_F(SequencerTest, ExposureTimesOutFromTheTriggerEdge) {
  auto m = Step(0, 0x001, 0, 100, 50);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  ASSERT_EQ(fw_seq_start(&s_, 1, 0), 0);
  StepAt(0);  // settle 0: triggers at once
  EXPECT_EQ(s_.trigger_ticks, 0u);
  EXPECT_FALSE(StepAt(49999).step_done);
  auto out = StepAt(50000);
  ASSERT_TRUE(out.step_done);
  EXPECT_EQ(out.event.flags, IMPASTO_STEP_XSYNC_TIMEOUT);
  EXPECT_EQ(out.event.xsync_ticks, 0u);
}

// A contact already closed when the trigger rises (stuck, or shorted wiring) confirms
// nothing: no edge after the trigger, the lamp stays on to the timeout, and the step is
// flagged stuck, not good.
TEST_F(SequencerTest, ContactClosedBeforeTheTriggerIsAStuckExposure) {
  auto m = Step(0, 0x001, 1, 100, 50);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  ASSERT_EQ(fw_seq_start(&s_, 1, 0), 0);
  StepAt(0, true);     // closes while settling: an edge before the trigger
  StepAt(1000, true);  // raises the trigger with the contact closed
  EXPECT_TRUE(s_.stuck);
  EXPECT_FALSE(StepAt(20000, false).step_done);  // even a release does not end it
  EXPECT_FALSE(StepAt(40000, true).step_done);   // nor a later close
  auto out = StepAt(51000, true);
  ASSERT_TRUE(out.step_done);
  EXPECT_EQ(out.event.flags, IMPASTO_STEP_XSYNC_STUCK);
  EXPECT_EQ(out.event.xsync_ticks, 0u);
  EXPECT_EQ(out.event.lamp_off_ticks, 51000u);
}

TEST_F(SequencerTest, ContactThatNeverReleasesEndsAtTheTimeoutFlagged) {
  auto m = Step(0, 0x002, 0, 100, 30);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  ASSERT_EQ(fw_seq_start(&s_, 1, 0), 0);
  StepAt(0);
  StepAt(2000, true);  // closes after the trigger: a real exposure start
  EXPECT_EQ(StepAt(29999, true).lamp_mask, 0x002);
  auto out = StepAt(30000, true);
  ASSERT_TRUE(out.step_done);
  EXPECT_EQ(out.event.flags, IMPASTO_STEP_XSYNC_NO_RELEASE);
  EXPECT_EQ(out.event.xsync_ticks, 2000u);
  EXPECT_EQ(out.event.xsync_release_ticks, 0u);
}

// Edges are the board's timestamps, not the poll's: a main loop that polls only every
// 7 ms still reports the exact close and release ticks.
TEST_F(SequencerTest, EdgeTimesComeFromTheBoardNotThePollRate) {
  auto m = Step(0, 0x004, 0, 100, 500);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  ASSERT_EQ(fw_seq_start(&s_, 1, 0), 0);
  StepAt(0);
  fw_seq_inputs in{};
  in.lamps_ready = true;
  in.lamp_current_ma = 6000;
  in.edge_count = 2;
  in.edges[0] = {3210, true};
  in.edges[1] = {4321, false};
  fw_seq_outputs out;
  fw_seq_step(&s_, &in, 7000, &out);
  EXPECT_FALSE(out.step_done);
  fw_seq_inputs none{};
  none.lamps_ready = true;
  fw_seq_step(&s_, &none, 14000, &out);
  ASSERT_TRUE(out.step_done);  // 14000 >= 4321 + margin
  EXPECT_EQ(out.event.xsync_ticks, 3210u);
  EXPECT_EQ(out.event.xsync_release_ticks, 4321u);
  EXPECT_EQ(out.event.flags, 0);
}

// The next step does not light until the core says its lamps may (minimum off-time): its
// lamp-on time is when it really lit, and the event says it waited.
TEST_F(SequencerTest, AStepWaitsDarkUntilItsLampsMayLight) {
  auto m = Step(0, 0x008, 0, 10, 1);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  ASSERT_EQ(fw_seq_start(&s_, 1, 0), 0);
  EXPECT_EQ(StepAt(0, false, 6000, /*ready=*/false).lamp_mask, 0);
  EXPECT_EQ(StepAt(150000, false, 6000, false).lamp_mask, 0);
  EXPECT_EQ(fw_seq_pending_mask(&s_), 0x008);
  EXPECT_EQ(StepAt(200000, false, 6000, true).lamp_mask, 0x008);
  EXPECT_EQ(fw_seq_pending_mask(&s_), 0);
  auto out = StepAt(201000);
  ASSERT_TRUE(out.step_done);
  EXPECT_EQ(out.event.lamp_on_ticks, 200000u);
  EXPECT_EQ(out.event.flags, IMPASTO_STEP_XSYNC_TIMEOUT | IMPASTO_STEP_LAMP_DELAYED);
}

TEST_F(SequencerTest, DarkStepAndDeadLampFlags) {
  auto dark = Step(0, 0, 0, 10, 1);
  auto lit = Step(1, 0x100, 0, 10, 1);
  ASSERT_EQ(fw_seq_load(&s_, &dark, &detail_), 0);
  ASSERT_EQ(fw_seq_load(&s_, &lit, &detail_), 0);
  ASSERT_EQ(fw_seq_start(&s_, 2, 0), 0);
  EXPECT_EQ(StepAt(0, false, 0).lamp_mask, 0);
  auto out = StepAt(1000, false, 0);
  ASSERT_TRUE(out.step_done);
  EXPECT_EQ(out.event.flags, IMPASTO_STEP_XSYNC_TIMEOUT);  // dark: no current expected
  EXPECT_FALSE(out.sequence_done);
  EXPECT_EQ(out.lamp_mask, 0);
  EXPECT_EQ(StepAt(1001, false, 10).lamp_mask, 0x100);  // lamp on one call later
  EXPECT_EQ(s_.lamp_on_ticks, 1001u);
  out = StepAt(2001, false, 10);
  ASSERT_TRUE(out.step_done);
  EXPECT_EQ(out.event.step_index, 1);
  EXPECT_EQ(out.event.flags, IMPASTO_STEP_XSYNC_TIMEOUT | IMPASTO_STEP_CURRENT_LOW);
  EXPECT_TRUE(out.sequence_done);
}

TEST_F(SequencerTest, AbortStopsOutputsOnTheNextStep) {
  auto m = Step(0, 0x1FF, 100, 10, 10);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  ASSERT_EQ(fw_seq_start(&s_, 1, 0), 0);
  EXPECT_EQ(StepAt(0).lamp_mask, 0x1FF);
  fw_seq_abort(&s_);
  auto out = StepAt(10);
  EXPECT_EQ(out.lamp_mask, 0);
  EXPECT_FALSE(out.trigger);
  EXPECT_FALSE(out.step_done);
}

}  // namespace
