// The controller's safety paths end to end: impasto_rig against impasto-fw-sim with the
// simulator's fault injection (firmware/README.md, "The simulator"): a stuck lamp, a
// brown-out, a hung MCU, a lossy, duplicating, reordering and corrupting link, a wedged
// owner, a lowered dose budget and a stuck X-sync contact.
#include <gtest/gtest.h>

#include <cstdio>
#include <thread>

#include "sim_fixture.h"

namespace impasto::fw_test {
namespace {

using rig::RigClient;
using rig::RigEvent;
using rig::RigOptions;
using Kind = RigEvent::Kind;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

using SimSafetyTest = SimTest;

// Issue: "Within 100 ms of `stuck N` the core latches and drops the relay."  The lamp is lit
// regardless of the mask (a shorted MOSFET) and draws current while the relay is on.
TEST_F(SimSafetyTest, StuckLampLatchesAndDropsTheRelayWithin100Ms) {
  auto c = Connect();
  ASSERT_TRUE(c);
  ASSERT_EQ(Get()["relay"], 1) << "armed: the lamp power is on";
  // The simulator's clock is CLOCK_MONOTONIC in us, as the host's steady clock: the latch's
  // own time stamp (SHUTDOWN.mcu_ticks) against the moment the fault was injected measures
  // the firmware's reaction, not how fast this test can poll a loaded machine.
  const uint32_t t0_us = static_cast<uint32_t>(rig::HostNowUs());
  ASSERT_EQ(Control("stuck 3"), "ok");
  auto e = Next(*c, Kind::kShutdown, milliseconds(2000));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->shutdown.reason, IMPASTO_SHUTDOWN_LAMP_STUCK_ON);
  const double latch_ms = static_cast<uint32_t>(e->shutdown.mcu_ticks - t0_us) / 1000.0;
  EXPECT_LT(latch_ms, 100.0);
  std::map<std::string, long> g = Get();
  EXPECT_EQ(g["relay"], 0);
  EXPECT_EQ(g["reason"], IMPASTO_SHUTDOWN_LAMP_STUCK_ON);
  EXPECT_EQ(g["current"], 0) << "no current once the master power is off";
  std::printf("stuck lamp: latched and relay dropped %.1f ms after the fault\n", latch_ms);
  // Clearing does not bring it back: the next arming finds the current again and re-latches.
  ASSERT_TRUE(c->ClearShutdown().ok());
  ASSERT_TRUE(c->Heartbeat().ok());
  std::this_thread::sleep_for(milliseconds(100));
  auto s = c->GetStatus();
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->state, IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(s->shutdown_reason, IMPASTO_SHUTDOWN_LAMP_STUCK_ON);
}

TEST_F(SimSafetyTest, BrownoutLatchesAndTheDoseSurvives) {
  auto c = Connect();
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->SetLamp(6, true).ok());
  std::this_thread::sleep_for(milliseconds(300));
  ASSERT_TRUE(c->SetLamp(6, false).ok());
  auto before = c->GetDose(6);
  ASSERT_TRUE(before.ok());
  EXPECT_GE(before->dose_ms, 290u);
  ASSERT_EQ(Control("brownout"), "ok");
  auto e = Next(*c, Kind::kStarting, milliseconds(1000));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->reset_cause, IMPASTO_RESET_BROWNOUT);
  Result<rig::ControllerStatus> s = MakeError(ErrorCode::kInternal, "not yet");
  for (int i = 0; i < 20 && !(s.ok() && s->state == IMPASTO_STATE_SHUTDOWN); ++i) {
    std::this_thread::sleep_for(milliseconds(100));
    s = c->GetStatus();
  }
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->shutdown_reason, IMPASTO_SHUTDOWN_BROWNOUT_RESET);
  auto after = c->GetDose(6);
  ASSERT_TRUE(after.ok()) << after.error().ToString();
  EXPECT_EQ(after->dose_ms, before->dose_ms);
  EXPECT_TRUE(after->restored);
}

// A hung MCU stops pulsing the lamp power (the relay drops at once, whatever the lamp pins
// hold); past the watchdog period the hang ends in a watchdog reset, latched.
TEST_F(SimSafetyTest, HungCoreDropsTheRelayAndTheWatchdogLatches) {
  auto c = Connect();
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->SetLamp(1, true).ok());
  EXPECT_EQ(Get()["lit"], 0x002);
  ASSERT_EQ(Control("hang 800"), "ok");
  std::this_thread::sleep_for(milliseconds(50));
  auto g = Get();
  EXPECT_EQ(g["hung"], 1);
  EXPECT_EQ(g["relay"], 0);
  EXPECT_EQ(g["lit"], 0) << "a lamp pin held high by a hung MCU lights nothing";
  auto e = Next(*c, Kind::kStarting, milliseconds(2000));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->reset_cause, IMPASTO_RESET_WATCHDOG);
  std::this_thread::sleep_for(milliseconds(300));
  g = Get();
  EXPECT_EQ(g["reason"], IMPASTO_SHUTDOWN_WATCHDOG_RESET);
  EXPECT_EQ(g["lamps"], 0);
}

// The link drops, duplicates, reorders and corrupts frames both ways.  Every command is
// still answered and executed exactly once: a 9-step sequence gives exactly 9 trigger
// pulses, lamp on/off pairs end dark, and the controller counts the retransmits it refused
// to re-run.
TEST_F(SimSafetyTest, FaultyLinkStillExecutesEachCommandExactlyOnce) {
  ASSERT_EQ(Control("seed 7"), "ok");
  auto c = Connect();
  ASSERT_TRUE(c);
  for (const char* f : {"link drop 0.1", "link dup 0.2", "link reorder 0.2",
                        "link corrupt 0.05"}) {
    ASSERT_EQ(Control(f), "ok");
  }
  for (int round = 0; round < 10; ++round) {
    const int lamp = round % 9;
    Status on = c->SetLamp(lamp, true);
    ASSERT_TRUE(on.ok()) << on.error().ToString();
    Status off = c->SetLamp(lamp, false);
    ASSERT_TRUE(off.ok()) << off.error().ToString();
  }
  std::vector<rig::SequenceStep> steps;
  for (int i = 0; i < 9; ++i) steps.push_back({static_cast<uint16_t>(1u << i), 5, 500, 200});
  // The loop above ended 10 ms ago at most: lamps 0 and 1 may still be resting.
  std::this_thread::sleep_for(milliseconds(250));
  const long pulses_before = Get()["pulses"];
  Status load = c->LoadSequence(steps);
  ASSERT_TRUE(load.ok()) << load.error().ToString();
  Status run = c->RunSequence(9);
  ASSERT_TRUE(run.ok()) << run.error().ToString();
  // Events can be lost on this link; the sequence's end is read from the controller.
  Result<rig::ControllerStatus> s = MakeError(ErrorCode::kInternal, "not yet");
  for (int i = 0; i < 60; ++i) {
    std::this_thread::sleep_for(milliseconds(50));
    s = c->GetStatus();
    if (s.ok() && s->state == IMPASTO_STATE_IDLE) break;
  }
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->state, IMPASTO_STATE_IDLE);
  EXPECT_EQ(s->lamp_mask, 0);
  auto g = Get();
  EXPECT_EQ(g["pulses"] - pulses_before, 9) << "RUN_SEQUENCE ran more (or less) than once";
  EXPECT_EQ(g["lamps"], 0);
  EXPECT_GT(g["drop"] + g["dup"] + g["reorder"] + g["corrupt"], 10) << "faults were injected";
  rig::LinkStats st = c->Stats();
  EXPECT_EQ(st.timeouts, 0u);
  EXPECT_GT(st.retransmits, 0u);
  std::printf("faulty link: %ld drops %ld dups %ld reorders %ld corrupt; host retransmits %llu,"
              " controller stale %u out-of-order %u\n",
              g["drop"], g["dup"], g["reorder"], g["corrupt"],
              static_cast<unsigned long long>(st.retransmits), s->rx_stale, s->rx_out_of_order);
}

// The owner (here: the test) stops making progress while a lamp is lit: the client stops
// heartbeating on its behalf after owner_timeout and the controller cuts the lamp 1 s later.
TEST_F(SimSafetyTest, WedgedOwnerLetsTheControllerShutTheLampOff) {
  RigOptions o;
  o.owner_timeout = milliseconds(300);
  auto c = Connect(o);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->SetLamp(4, true).ok());
  const auto t0 = Clock::now();
  std::this_thread::sleep_for(milliseconds(2500));  // wedged: no call at all
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  auto g = Get();
  EXPECT_EQ(g["lamps"], 0);
  EXPECT_EQ(g["reason"], IMPASTO_SHUTDOWN_HEARTBEAT_LOST);
  EXPECT_GT(c->Stats().heartbeats_withheld, 0u);
  EXPECT_GT(s, 1.3);  // 0.3 s of owner timeout + 1 s of heartbeat rule, at least
}

// A budget lowered by the host is enforced in firmware: 400 ms of light for lamp 2, then a
// latched DOSE_BUDGET; raising it past the compiled ceiling is refused.
TEST_F(SimSafetyTest, LoweredDoseBudgetIsEnforcedByTheController) {
  auto c = Connect();
  ASSERT_TRUE(c);
  auto d = c->GetDose(2);
  ASSERT_TRUE(d.ok());
  rig::DoseLimit over{2, d->window_ceiling_ms + 1, d->max_on_ms, d->min_off_ms};
  Status refused = c->SetDoseLimit(over);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("ceiling"), std::string::npos);
  ASSERT_TRUE(c->SetDoseLimit({2, 400, d->max_on_ms, d->min_off_ms}).ok());
  ASSERT_TRUE(c->SetLamp(2, true).ok());
  auto e = Next(*c, Kind::kShutdown, milliseconds(2000));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->shutdown.reason, IMPASTO_SHUTDOWN_DOSE_BUDGET);
  EXPECT_EQ(e->shutdown.detail, 2);
  auto after = c->GetDose(2);
  ASSERT_TRUE(after.ok());
  // Cut at the first poll past the budget: the simulator polls every 1 ms, but a loaded
  // 2-core machine can deschedule it for a while (the light it gives then is counted too).
  EXPECT_GE(after->window_ms, 400u);
  EXPECT_LT(after->window_ms, 600u);
}

TEST_F(SimSafetyTest, StuckXsyncContactFlagsEveryStep) {
  ASSERT_EQ(Control("xsync stuck"), "ok");
  auto c = Connect();
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->LoadSequence({{0x001, 2, 100, 40}, {0x002, 2, 100, 40}}).ok());
  ASSERT_TRUE(c->RunSequence(2).ok());
  for (int i = 0; i < 2; ++i) {
    auto e = Next(*c, Kind::kStepDone, milliseconds(2000));
    ASSERT_TRUE(e) << "step " << i;
    EXPECT_EQ(e->step.flags & IMPASTO_STEP_XSYNC_FAULTS, IMPASTO_STEP_XSYNC_STUCK);
    EXPECT_GE(e->step.lamp_off_ticks - e->step.trigger_ticks, 40000u);  // held to the timeout
  }
  auto s = c->GetStatus();
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->xsync_faults, 2);
}

}  // namespace
}  // namespace impasto::fw_test
