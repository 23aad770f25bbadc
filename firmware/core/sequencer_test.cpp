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
  fw_seq_outputs StepAt(uint32_t now, bool xsync = false, uint16_t ma = 6000) {
    fw_seq_inputs in{xsync, ma};
    fw_seq_outputs out;
    fw_seq_step(&s_, &in, now, &out);
    return out;
  }
  fw_sequencer s_;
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
  out = StepAt(t0 + 12000, /*xsync=*/true, 6100);
  ASSERT_TRUE(out.step_done);
  EXPECT_TRUE(out.sequence_done);
  EXPECT_EQ(out.lamp_mask, 0);
  EXPECT_EQ(out.event.lamp_on_ticks, t0);
  EXPECT_EQ(out.event.trigger_ticks, t0 + 10000);
  EXPECT_EQ(out.event.xsync_ticks, t0 + 12000);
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

TEST_F(SequencerTest, XsyncSampledBeforeTheTriggerEdgeIsIgnored) {
  auto m = Step(0, 0x001, 1, 100, 50);
  ASSERT_EQ(fw_seq_load(&s_, &m, &detail_), 0);
  ASSERT_EQ(fw_seq_start(&s_, 1, 0), 0);
  StepAt(0, true);
  StepAt(1000, true);  // raises the trigger with a stale X-sync in the inputs
  EXPECT_FALSE(s_.xsync_seen);
  StepAt(1050, true);
  EXPECT_TRUE(s_.xsync_seen);
  EXPECT_EQ(s_.xsync_ticks, 1050u);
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
