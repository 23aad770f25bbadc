// The host client (impasto_rig) against the firmware core running as impasto-fw-sim: the
// whole link, the sequencer in real time, each safety path, reconnect, a lossy link and bad
// input.  Timing bounds come from the firmware constants (core.h) plus the sim's 1 ms poll.
#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <thread>

#include "child_process.h"
#include "sim_fixture.h"
#include "rig/rig_client.h"

namespace impasto::fw_test {

namespace {

using rig::RigClient;
using rig::RigEvent;
using rig::RigOptions;
using rig::SequenceStep;
using Kind = RigEvent::Kind;
using std::chrono::milliseconds;

TEST_F(SimTest, NineStepSequenceReportsOrderedTimedEvents) {
  auto c = Connect();
  ASSERT_TRUE(c);
  EXPECT_EQ(c->identity().lamp_count, 9);
  ASSERT_TRUE(c->LoadSequence(NineSteps(20, 200)).ok());
  ASSERT_TRUE(c->RunSequence(9).ok());
  uint32_t last_xsync = 0;
  for (int i = 0; i < 9; ++i) {
    auto e = Next(*c, Kind::kStepDone, milliseconds(3000));
    ASSERT_TRUE(e) << "step " << i;
    EXPECT_EQ(e->step.step_index, i);
    EXPECT_EQ(e->step.lamp_mask, 1u << i);
    EXPECT_EQ(e->step.flags, 0) << "sim X-sync comes 2 ms after the trigger";
    // settle 20 ms, X-sync 2 ms after the edge: never early; late by at most 80 ms (the sim
    // polls every 1 ms, but a loaded 2-core CI machine deschedules it for tens of ms).
    uint32_t settle = e->step.trigger_ticks - e->step.lamp_on_ticks;
    uint32_t xsync = e->step.xsync_ticks - e->step.trigger_ticks;
    EXPECT_GE(settle, 20000u);
    EXPECT_LT(settle, 100000u);
    EXPECT_GE(xsync, 2000u);
    EXPECT_LT(xsync, 82000u);
    EXPECT_EQ(e->step.lamp_current_ma, 6250);  // sim: 6.25 A per lit lamp
    if (i > 0) {
      EXPECT_GT(e->step.lamp_on_ticks, last_xsync);
    }
    last_xsync = e->step.xsync_ticks;
    ASSERT_TRUE(e->trigger_host_us.has_value());
    EXPECT_NEAR(static_cast<double>(*e->trigger_host_us), static_cast<double>(rig::HostNowUs()),
                1e6);  // the mapped trigger time happened within the last second
  }
  auto done = Next(*c, Kind::kSequenceDone, milliseconds(1000));
  ASSERT_TRUE(done);
  EXPECT_EQ(done->steps_done, 9);
  EXPECT_EQ(SimLamps(), 0u);
  EXPECT_NE(Control("get").find("pulses=9"), std::string::npos);
  EXPECT_EQ(c->Stats().event_gaps, 0u);
}

TEST_F(SimTest, ClockSyncSeesTheSimulatorsClockAsTheHostsOwn) {
  auto c = Connect();
  ASSERT_TRUE(c);
  std::this_thread::sleep_for(milliseconds(1600));  // > 1 s of heartbeats: a rate is fitted
  rig::LinkStats s = c->Stats();
  // Both sides read CLOCK_MONOTONIC: the fitted rate error must be near 0.  Bound: 7 ms of
  // scheduling noise over the 1.5 s span, ~5000 ppm (a wrong tick rate would be >= 1e5).
  EXPECT_LT(std::abs(s.clock_rate_ppm), 5000.0);
  auto ticks = c->Heartbeat();
  ASSERT_TRUE(ticks.ok());
  auto host = c->McuToHostUs(*ticks);
  ASSERT_TRUE(host.has_value());
  EXPECT_NEAR(static_cast<double>(*host), static_cast<double>(rig::HostNowUs()), 20000.0);
}

TEST_F(SimTest, MissingXsyncTimesOutEachStep) {
  ASSERT_EQ(Control("xsync never"), "ok");
  auto c = Connect();
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->LoadSequence({{0x001, 0, 100, 30}}).ok());
  ASSERT_TRUE(c->RunSequence(1).ok());
  auto e = Next(*c, Kind::kStepDone, milliseconds(2000));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->step.flags & IMPASTO_STEP_XSYNC_TIMEOUT, IMPASTO_STEP_XSYNC_TIMEOUT);
  EXPECT_EQ(e->step.xsync_ticks, 0u);
}

TEST_F(SimTest, HeartbeatLossSwitchesOffAndLatchesUntilClear) {
  RigOptions o;
  o.heartbeat = false;  // the host "dies" after its one manual heartbeat
  auto c = Connect(o);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->Heartbeat().ok());
  auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(c->SetLamp(2, true).ok());
  EXPECT_EQ(SimLamps(), 0x004u);
  auto e = Next(*c, Kind::kShutdown, milliseconds(3000));
  ASSERT_TRUE(e);
  double waited_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // 4 x 250 ms from the heartbeat's arrival, which precedes t0 by its half round trip; the
  // slack both ways is for a loaded machine.
  EXPECT_GE(waited_s, 0.8);
  EXPECT_LT(waited_s, 1.8);
  EXPECT_EQ(e->shutdown.reason, IMPASTO_SHUTDOWN_HEARTBEAT_LOST);
  EXPECT_EQ(e->shutdown.lamp_mask_before, 0x004);
  EXPECT_EQ(SimLamps(), 0u);
  ASSERT_TRUE(c->Heartbeat().ok());
  Status refused = c->SetLamp(2, true);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("shut down"), std::string::npos);
  ASSERT_TRUE(c->ClearShutdown().ok());
  ASSERT_TRUE(c->Heartbeat().ok());
  // The lamp rests its minimum off-time (200 ms) from the shutdown before it may relight.
  std::this_thread::sleep_for(milliseconds(250));
  ASSERT_TRUE(c->SetLamp(2, true).ok());
  ASSERT_TRUE(c->SetLamp(2, false).ok());
  auto dose = c->GetDose(2);
  ASSERT_TRUE(dose.ok());
  EXPECT_GE(dose->dose_ms, 950u);  // the first switch-on lasted ~1 s
}

TEST_F(SimTest, DoorOpeningMidSequenceShutsDown) {
  auto c = Connect();
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->LoadSequence(NineSteps(300, 100)).ok());
  ASSERT_TRUE(c->RunSequence(9).ok());
  std::this_thread::sleep_for(milliseconds(100));
  EXPECT_EQ(SimLamps(), 0x001u);
  ASSERT_EQ(Control("door open"), "ok");
  auto e = Next(*c, Kind::kShutdown, milliseconds(1000));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->shutdown.reason, IMPASTO_SHUTDOWN_DOOR_OPEN);
  EXPECT_EQ(SimLamps(), 0u);
  EXPECT_FALSE(c->ClearShutdown().ok());  // refused while the door is open
  ASSERT_EQ(Control("door closed"), "ok");
  std::this_thread::sleep_for(milliseconds(20));
  EXPECT_TRUE(c->ClearShutdown().ok());
}

TEST_F(SimTest, McuResetIsReportedAndTheClientReidentifies) {
  auto c = Connect();
  ASSERT_TRUE(c);
  ASSERT_EQ(Control("reset 4"), "ok");  // a watchdog reset
  auto e = Next(*c, Kind::kStarting, milliseconds(1000));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->reset_cause, IMPASTO_RESET_WATCHDOG);
  // The supervisor re-identifies within a heartbeat period or two; then commands work.
  Result<rig::ControllerStatus> s = MakeError(ErrorCode::kInternal, "not yet");
  for (int i = 0; i < 20 && !(s.ok() && s->state == IMPASTO_STATE_SHUTDOWN); ++i) {
    std::this_thread::sleep_for(milliseconds(100));
    s = c->GetStatus();
  }
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->state, IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(s->shutdown_reason, IMPASTO_SHUTDOWN_WATCHDOG_RESET);
  EXPECT_EQ(s->reset_cause, IMPASTO_RESET_WATCHDOG);
  EXPECT_TRUE(c->ClearShutdown().ok());
}

}  // namespace
}  // namespace impasto::fw_test
