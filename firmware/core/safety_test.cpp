// The controller's safety rules against the core, each at the bound its constant states
// (core.h, dose.h): stuck lamp and over-current from the continuous current reading, the
// master lamp power, the rolling dose budget, the minimum off-time, counters that survive a
// reset, and the reset causes that latch.
#include <gtest/gtest.h>

#include <cstring>

#include "firmware/core/core_fixture.h"

namespace impasto::fw_test {
namespace {

class SafetyTest : public CoreTest {
 protected:
  void SetUp() override {
    CoreTest::SetUp();
    StartSession(&core_, &seq_);
    TakeFrames();
  }
};

// v1 could not see a lamp lit while commanded off.  Now current while every lamp is off
// latches LAMP_STUCK_ON after the 20 ms debounce and drops the master lamp power.
TEST_F(SafetyTest, CurrentWhileDarkIsAStuckLampAndCutsLampPower) {
  Advance(&core_, 1000);
  EXPECT_TRUE(Board().lamp_power);
  Board().current_ma = FW_LAMP_NOMINAL_MA;  // a shorted MOSFET: one lamp's current
  Advance(&core_, FW_STUCK_DEBOUNCE_US - 1000, 100);
  EXPECT_NE(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
  Advance(&core_, 2000, 100);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
  EXPECT_FALSE(Board().lamp_power);
  EXPECT_FALSE(fw_core_lamp_power(&core_));
  auto ev = ShutdownEvent(TakeFrames());
  EXPECT_EQ(ev.reason, IMPASTO_SHUTDOWN_LAMP_STUCK_ON);
  EXPECT_EQ(ev.detail, FW_LAMP_NOMINAL_MA / 100u);
  // Power stays off while latched, however the host heartbeats.
  Heartbeat();
  Advance(&core_, 5000);
  EXPECT_FALSE(Board().lamp_power);
}

TEST_F(SafetyTest, CurrentBelowTheStuckThresholdOrBrieferThanTheDebounceIsTolerated) {
  Board().current_ma = FW_STUCK_MA;  // at the threshold, not above
  Advance(&core_, 100000, 1000);
  Board().current_ma = 3 * FW_LAMP_NOMINAL_MA;  // a glitch of 10 ms
  Advance(&core_, 10000, 1000);
  Board().current_ma = 0;
  Advance(&core_, 50000, 1000);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_IDLE);
}

TEST_F(SafetyTest, OverCurrentWithALampLitLatchesButInrushDoesNot) {
  ASSERT_EQ(SetLamp(2, true).msg_id, IMPASTO_MSG_ACK);
  Board().current_ma = 7 * FW_LAMP_NOMINAL_MA;  // a cold filament's inrush: 8x, 40 ms
  Board().ma_per_lamp = FW_LAMP_NOMINAL_MA;
  Advance(&core_, 40000, 1000);
  Board().current_ma = 0;
  Advance(&core_, 100000, 1000);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_MANUAL);
  // A second lamp stuck on beside the lit one: 2 lamps' current, above 1 lamp's band.
  Board().current_ma = FW_LAMP_NOMINAL_MA;
  Advance(&core_, FW_OVERCURRENT_DEBOUNCE_US + 2000, 1000);
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_OVERCURRENT);
  EXPECT_EQ(Board().lamps, 0);
}

// The lamp power needs the core's continued activity: it is pulsed once per poll while a
// host is armed, held off otherwise (the board's monostable turns missing pulses into off).
TEST_F(SafetyTest, LampPowerIsPulsedPerPollOnlyWhileArmed) {
  uint32_t before = Board().lamp_power_pulses;
  Advance(&core_, 10000, 1000);
  EXPECT_EQ(Board().lamp_power_pulses - before, 10u);
  // The host goes silent while dark: disarmed after 1 s, and the power goes off.
  Advance(&core_, FW_HEARTBEAT_PERIOD_MS * FW_HEARTBEAT_MISSES * 1000u + 2000u, 1000);
  EXPECT_FALSE(Board().lamp_power);
  before = Board().lamp_power_pulses;
  Advance(&core_, 10000, 1000);
  EXPECT_EQ(Board().lamp_power_pulses, before);
}

// v1: 19.8 s on / 0.1 s off ran at 99 % duty for an hour.  Now the rest between switch-ons
// is at least 200 ms, and the rolling budget (600 s per lamp per hour) latches DOSE_BUDGET.
TEST_F(SafetyTest, DutyCycleAbuseHitsTheRollingBudget) {
  const uint32_t on_us = 19800000, off_us = 200000;
  int cycles = 0;
  while (fw_core_state(&core_) != IMPASTO_STATE_SHUTDOWN && cycles < 200) {
    impasto_frame r = SetLamp(0, true);
    if (r.msg_id != IMPASTO_MSG_ACK) break;
    Live(on_us, 10000);
    if (fw_core_state(&core_) == IMPASTO_STATE_SHUTDOWN) break;
    ASSERT_EQ(SetLamp(0, false).msg_id, IMPASTO_MSG_ACK);
    Live(off_us, 10000);
    ++cycles;
  }
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_DOSE_BUDGET);
  EXPECT_EQ(core_.shutdown_detail, 0);
  EXPECT_EQ(Board().lamps, 0);
  // 600 s of light at 19.8 s per cycle: the 31st switch-on trips it (30 x 19.8 = 594 s).
  EXPECT_EQ(cycles, 30);
  const impasto_msg_dose d = Dose(0);
  EXPECT_GE(d.window_ms, FW_DOSE_WINDOW_CEILING_MS);
  EXPECT_LE(d.window_ms, FW_DOSE_WINDOW_CEILING_MS + 20);  // one 10 ms poll late at most
}

TEST_F(SafetyTest, MinimumOffTimeRefusesAQuickRelight) {
  ASSERT_EQ(SetLamp(4, true).msg_id, IMPASTO_MSG_ACK);
  Advance(&core_, 50000, 1000);
  ASSERT_EQ(SetLamp(4, false).msg_id, IMPASTO_MSG_ACK);
  Advance(&core_, 100000, 1000);  // 0.1 s off
  impasto_frame r = SetLamp(4, true);
  EXPECT_EQ(NakReason(r), IMPASTO_NAK_LAMP_RESTING);
  EXPECT_EQ(r.payload[1], 4);
  EXPECT_EQ(Board().lamps, 0);
  EXPECT_EQ(SetLamp(5, true).msg_id, IMPASTO_MSG_ACK);  // another lamp is not resting
  Advance(&core_, FW_MIN_OFF_FLOOR_MS * 1000u - 100000u, 1000);
  EXPECT_EQ(SetLamp(4, true).msg_id, IMPASTO_MSG_ACK);
}

// A sequence step reusing the previous step's lamp waits out the rest, dark, and says so.
TEST_F(SafetyTest, SequenceStepsSharingALampRestBetweenThem) {
  Board().ma_per_lamp = FW_LAMP_NOMINAL_MA;
  ASSERT_EQ(LoadAndRun({0x001, 0x001}, 1, 5).msg_id, IMPASTO_MSG_ACK);
  std::vector<impasto_msg_step_done> steps;
  for (int t = 0; t < 400; ++t) {
    Advance(&core_, 1000, 1000);
    for (const auto& f : TakeFrames()) {
      impasto_msg_step_done e;
      if (f.msg_id == IMPASTO_MSG_STEP_DONE &&
          impasto_decode_step_done(f.payload, f.payload_len, &e)) {
        steps.push_back(e);
      }
    }
  }
  ASSERT_EQ(steps.size(), 2u);
  EXPECT_GE(steps[1].lamp_on_ticks - steps[0].lamp_off_ticks, FW_MIN_OFF_FLOOR_MS * 1000u);
  EXPECT_TRUE(steps[1].flags & IMPASTO_STEP_LAMP_DELAYED);
  EXPECT_FALSE(steps[0].flags & IMPASTO_STEP_LAMP_DELAYED);
}

TEST_F(SafetyTest, HostMayLowerLimitsButNeverRaiseThemPastTheCeiling) {
  EXPECT_EQ(NakReason(SetDoseLimit(0, FW_DOSE_WINDOW_CEILING_MS + 1, 1000, 500)),
            IMPASTO_NAK_ABOVE_CEILING);
  EXPECT_EQ(NakReason(SetDoseLimit(0, 1000, FW_MAX_ON_CEILING_MS + 1, 500)),
            IMPASTO_NAK_ABOVE_CEILING);
  EXPECT_EQ(NakReason(SetDoseLimit(0, 1000, 1000, FW_MIN_OFF_FLOOR_MS - 1)),
            IMPASTO_NAK_ABOVE_CEILING);
  EXPECT_EQ(NakReason(SetDoseLimit(9, 1000, 1000, 500)), IMPASTO_NAK_BAD_LAMP);
  // A per-artwork budget of 1.5 s for lamp 3, 1 s per switch-on.
  ASSERT_EQ(SetDoseLimit(3, 1500, 1000, 500).msg_id, IMPASTO_MSG_ACK);
  impasto_msg_dose d = Dose(3);
  EXPECT_EQ(d.window_limit_ms, 1500u);
  EXPECT_EQ(d.max_on_ms, 1000u);
  EXPECT_EQ(d.min_off_ms, 500u);
  EXPECT_EQ(d.window_ceiling_ms, FW_DOSE_WINDOW_CEILING_MS);
  EXPECT_EQ(d.window_s, FW_DOSE_WINDOW_S);
  EXPECT_EQ(Dose(2).window_limit_ms, FW_DOSE_WINDOW_CEILING_MS);  // others unchanged
  // A sequence whose worst case (settle + window) is over the per-switch-on limit: refused.
  impasto_frame r = LoadAndRun({0x008}, 500, 600);
  EXPECT_EQ(NakReason(r), IMPASTO_NAK_BAD_DURATION);
  // Within it, but two steps' worst case (2 x 0.8 s) exceed the 1.5 s budget: refused
  // before any light rather than cut off half-way.
  r = LoadAndRun({0x008, 0x008}, 300, 500);
  EXPECT_EQ(NakReason(r), IMPASTO_NAK_DOSE_BUDGET);
  EXPECT_EQ(r.payload[1], 3);
  // Manual light: cut at the per-switch-on limit.
  ASSERT_EQ(SetLamp(3, true).msg_id, IMPASTO_MSG_ACK);
  Live(1100000);
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_MAX_ON_TIME);
  EXPECT_EQ(core_.shutdown_detail, 3);
}

// Counters live in backup RAM as two checksummed copies: a reset keeps them (and says so),
// a corrupt copy falls back to the other, two corrupt copies start from zero, unflagged.
TEST_F(SafetyTest, DoseCountersSurviveResetsAndCorruption) {
  ASSERT_EQ(SetLamp(1, true).msg_id, IMPASTO_MSG_ACK);
  Live(300000);
  ASSERT_EQ(SetLamp(1, false).msg_id, IMPASTO_MSG_ACK);
  ASSERT_EQ(SetDoseLimit(1, 100000, 5000, 1000).msg_id, IMPASTO_MSG_ACK);
  const uint32_t dose = Dose(1).dose_ms;
  EXPECT_GE(dose, 300u);
  // A watchdog reset mid-night: the core starts over on the same backup RAM.
  Reset(/*wipe_persist=*/false);
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_PIN, Board().now_ticks);
  seq_ = 1;
  StartSession(&core_, &seq_);
  TakeFrames();
  impasto_msg_dose d = Dose(1);
  EXPECT_EQ(d.dose_ms, dose);
  EXPECT_EQ(d.window_ms, dose);
  EXPECT_EQ(d.window_limit_ms, 100000u);  // a lowered limit is not lost either
  EXPECT_EQ(d.flags, IMPASTO_DOSE_RESTORED);
  // Corrupt the newer copy: the older one (one store behind) is used.
  const size_t slot = sizeof(fw_dose_state);
  uint32_t gen0, gen1;
  std::memcpy(&gen0, PersistBytes() + 4, 4);
  std::memcpy(&gen1, PersistBytes() + slot + 4, 4);
  const size_t newer = gen0 > gen1 ? 0 : slot, older = gen0 > gen1 ? slot : 0;
  PersistBytes()[newer + 40] ^= 0xFF;
  Reset(false);
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_PIN, Board().now_ticks);
  EXPECT_TRUE(core_.dose.restored);
  EXPECT_EQ(core_.dose.s.lamp[1].total_ms, dose);
  // Both corrupt: zero, and the host is told it is not restored.
  PersistBytes()[older + 40] ^= 0xFF;
  Reset(false);
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_PIN, Board().now_ticks);
  EXPECT_FALSE(core_.dose.restored);
  EXPECT_EQ(core_.dose.s.lamp[1].total_ms, 0u);
  EXPECT_EQ(core_.dose.s.lamp[1].window_limit_ms, FW_DOSE_WINDOW_CEILING_MS);
}

// A reset in the middle of a sequence, mid-exposure: everything dark at once, the dose up to
// the last poll kept, and the watchdog / brown-out / unknown causes latch.
TEST_F(SafetyTest, ResetMidExposureLeavesItDarkCountedAndLatched) {
  Board().ma_per_lamp = FW_LAMP_NOMINAL_MA;
  ASSERT_EQ(LoadAndRun({0x010}, 10, 500).msg_id, IMPASTO_MSG_ACK);
  Advance(&core_, 100000, 1000);  // lit 100 ms, exposing
  ASSERT_EQ(Board().lamps, 0x010);
  const uint32_t lit_ms = core_.dose.s.lamp[4].total_ms;
  EXPECT_GE(lit_ms, 99u);
  for (uint8_t cause : {IMPASTO_RESET_WATCHDOG, IMPASTO_RESET_BROWNOUT, IMPASTO_RESET_UNKNOWN}) {
    Reset(false);
    Board().lamps = 0x010;  // what the pins held when the reset hit
    fw_core_init(&core_, IMPASTO_BOARD_POSIX, cause, Board().now_ticks);
    EXPECT_EQ(Board().lamps, 0);
    EXPECT_FALSE(Board().lamp_power);
    EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);
    EXPECT_EQ(core_.dose.s.lamp[4].total_ms, lit_ms);
  }
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_UNKNOWN_RESET);
  Reset(false);
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_BROWNOUT, Board().now_ticks);
  EXPECT_EQ(core_.shutdown_reason, IMPASTO_SHUTDOWN_BROWNOUT_RESET);
  Reset(false);
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_POWER_ON, Board().now_ticks);
  EXPECT_NE(fw_core_state(&core_), IMPASTO_STATE_SHUTDOWN);  // power-on is a clean start
}

// A stuck X-sync contact "confirms" nothing: each step is flagged and counted in STATUS.
TEST_F(SafetyTest, StuckXsyncIsFlaggedAndCounted) {
  Board().xsync = true;  // closed before anything starts
  Advance(&core_, 1000);
  Board().ma_per_lamp = FW_LAMP_NOMINAL_MA;
  ASSERT_EQ(LoadAndRun({0x001, 0x002}, 1, 20).msg_id, IMPASTO_MSG_ACK);
  int flagged = 0;
  for (int t = 0; t < 100; ++t) {
    Advance(&core_, 1000, 1000);
    for (const auto& f : TakeFrames()) {
      impasto_msg_step_done e;
      if (f.msg_id == IMPASTO_MSG_STEP_DONE &&
          impasto_decode_step_done(f.payload, f.payload_len, &e)) {
        EXPECT_EQ(e.flags & IMPASTO_STEP_XSYNC_FAULTS, IMPASTO_STEP_XSYNC_STUCK);
        EXPECT_EQ(e.lamp_off_ticks - e.trigger_ticks, 20000u);  // held to the timeout
        ++flagged;
      }
    }
  }
  EXPECT_EQ(flagged, 2);
  EXPECT_EQ(Status().xsync_faults, 2);
}

}  // namespace
}  // namespace impasto::fw_test
