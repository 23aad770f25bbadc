// The golden MCU-to-host vectors of protocol/vectors/frames.txt through the host's own
// decode path (DecodeEventFrame for events), field by field against the file.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/paths.h"
#include "protocol/vectors/vectors.h"
#include "rig/rig_client.h"

namespace impasto::rig {
namespace {

using protocol_vectors::Vector;

impasto_frame Deframe(const std::vector<uint8_t>& bytes) {
  impasto_deframer d;
  impasto_deframer_init(&d);
  impasto_frame f{};
  impasto_deframe_result r = IMPASTO_DEFRAME_PENDING;
  for (uint8_t b : bytes) r = impasto_deframer_push(&d, b, &f);
  EXPECT_EQ(r, IMPASTO_DEFRAME_OK);
  return f;
}

class RigVectors : public ::testing::Test {
 protected:
  void SetUp() override {
    auto loaded = protocol_vectors::Load(SourceDir() / "protocol/vectors/frames.txt");
    ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
    vectors_ = std::move(*loaded);
  }
  impasto_frame Find(const std::string& name) const {
    for (const Vector& v : vectors_) {
      if (v.name == name) return Deframe(v.bytes);
    }
    ADD_FAILURE() << "vector " << name << " missing from frames.txt";
    return impasto_frame{};
  }
  bool Contains(const RigEvent& e, const std::string& text) const {
    return DescribeEvent(e).find(text) != std::string::npos;
  }
  std::vector<Vector> vectors_;
};

TEST_F(RigVectors, StepDoneCarriesEveryEdgeTime) {
  auto step = DecodeEventFrame(Find("step_done"));
  ASSERT_TRUE(step.has_value());
  EXPECT_EQ(step->kind, RigEvent::Kind::kStepDone);
  EXPECT_EQ(step->event_seq, 5);
  EXPECT_EQ(step->step.step_index, 2);
  EXPECT_EQ(step->step.lamp_mask, 4);
  EXPECT_EQ(step->step.lamp_on_ticks, 1000000u);
  EXPECT_EQ(step->step.trigger_ticks, 1200000u);
  EXPECT_EQ(step->step.xsync_ticks, 1202000u);
  EXPECT_EQ(step->step.xsync_release_ticks, 1235000u);
  EXPECT_EQ(step->step.lamp_off_ticks, 1240000u);
  EXPECT_EQ(step->step.lamp_current_ma, 6250);
  EXPECT_EQ(step->step.flags, 0);
  EXPECT_TRUE(Contains(*step, "release=1235000 off=1240000")) << DescribeEvent(*step);
  EXPECT_FALSE(Contains(*step, "X-SYNC"));

  auto stuck = DecodeEventFrame(Find("step_done_xsync_stuck"));
  ASSERT_TRUE(stuck.has_value());
  EXPECT_EQ(stuck->event_seq, 0xFFFF);
  EXPECT_EQ(stuck->step.step_index, 31);
  EXPECT_EQ(stuck->step.lamp_mask, 0x1FF);
  EXPECT_EQ(stuck->step.lamp_on_ticks, 0xFFFF0000u);  // across the 32-bit tick wrap
  EXPECT_EQ(stuck->step.lamp_off_ticks, 0x1000u);
  EXPECT_EQ(stuck->step.xsync_ticks, 0u);  // 0: no edge
  EXPECT_EQ(stuck->step.flags, IMPASTO_STEP_XSYNC_STUCK | IMPASTO_STEP_CURRENT_LOW);
  EXPECT_TRUE(Contains(*stuck, "X-SYNC STUCK CLOSED")) << DescribeEvent(*stuck);
  EXPECT_TRUE(Contains(*stuck, "CURRENT LOW"));
}

TEST_F(RigVectors, ShutdownStartingAndDoneEventsDecode) {
  auto shut = DecodeEventFrame(Find("shutdown_heartbeat"));
  ASSERT_TRUE(shut.has_value());
  EXPECT_EQ(shut->kind, RigEvent::Kind::kShutdown);
  EXPECT_EQ(shut->event_seq, 7);
  EXPECT_EQ(shut->shutdown.reason, IMPASTO_SHUTDOWN_HEARTBEAT_LOST);
  EXPECT_EQ(shut->shutdown.mcu_ticks, 5000000u);
  EXPECT_EQ(shut->shutdown.lamp_mask_before, 0x1FF);
  EXPECT_TRUE(Contains(*shut, "host heartbeat lost")) << DescribeEvent(*shut);

  auto budget = DecodeEventFrame(Find("shutdown_dose_budget"));
  ASSERT_TRUE(budget.has_value());
  EXPECT_EQ(budget->shutdown.reason, IMPASTO_SHUTDOWN_DOSE_BUDGET);
  EXPECT_EQ(budget->shutdown.detail, 3);  // the lamp
  EXPECT_EQ(budget->shutdown.lamp_mask_before, 0x008);
  EXPECT_TRUE(Contains(*budget, "dose budget")) << DescribeEvent(*budget);

  auto stuck_on = DecodeEventFrame(Find("shutdown_lamp_stuck_on"));
  ASSERT_TRUE(stuck_on.has_value());
  EXPECT_EQ(stuck_on->shutdown.reason, IMPASTO_SHUTDOWN_LAMP_STUCK_ON);
  EXPECT_EQ(stuck_on->shutdown.detail, 12);  // 1.2 A while dark
  EXPECT_TRUE(Contains(*stuck_on, "stuck lamp")) << DescribeEvent(*stuck_on);

  auto start = DecodeEventFrame(Find("starting_watchdog"));
  ASSERT_TRUE(start.has_value());
  EXPECT_EQ(start->kind, RigEvent::Kind::kStarting);
  EXPECT_EQ(start->reset_cause, IMPASTO_RESET_WATCHDOG);
  auto brownout = DecodeEventFrame(Find("starting_brownout"));
  ASSERT_TRUE(brownout.has_value());
  EXPECT_EQ(brownout->reset_cause, IMPASTO_RESET_BROWNOUT);

  auto done = DecodeEventFrame(Find("sequence_done"));
  ASSERT_TRUE(done.has_value());
  EXPECT_EQ(done->kind, RigEvent::Kind::kSequenceDone);
  EXPECT_EQ(done->event_seq, 6);
  EXPECT_EQ(done->steps_done, 9);
}

TEST_F(RigVectors, EveryEventVectorIsAnEventAndNoReplyIs) {
  int events = 0;
  int replies = 0;
  for (const Vector& v : vectors_) {
    if (v.msg_id < IMPASTO_MSG_ACK || !v.expect.empty()) continue;  // commands
    SCOPED_TRACE(v.name);
    impasto_frame f = Deframe(v.bytes);
    auto e = DecodeEventFrame(f);
    if (v.msg_id >= IMPASTO_MSG_STARTING) {
      EXPECT_EQ(f.seq, 0);  // events carry seq 0
      ASSERT_TRUE(e.has_value());
      EXPECT_FALSE(DescribeEvent(*e).empty());
      ++events;
    } else {
      EXPECT_NE(f.seq, 0);  // replies carry their command's seq
      EXPECT_FALSE(e.has_value()) << "a reply is not an event";
      ++replies;
    }
  }
  EXPECT_GE(events, 8);
  EXPECT_GE(replies, 9);
}

TEST_F(RigVectors, EventsOfTheWrongLengthAreRefused) {
  // A v1 STEP_DONE (20 bytes: no release or lamp-off time) and one byte over must not decode.
  impasto_frame f = Find("step_done");
  ASSERT_EQ(f.payload_len, 28);
  impasto_frame v1 = f;
  v1.payload_len = 20;
  EXPECT_FALSE(DecodeEventFrame(v1).has_value());
  impasto_frame longer = f;
  longer.payload_len = 29;
  EXPECT_FALSE(DecodeEventFrame(longer).has_value());
}

TEST_F(RigVectors, EveryMcuToHostVectorHasAKnownReplyOrEventId) {
  int m2h = 0;
  for (const Vector& v : vectors_) {
    if (v.msg_id < IMPASTO_MSG_ACK) continue;
    impasto_frame f = Deframe(v.bytes);
    EXPECT_NE(impasto_msg_name(f.msg_id), nullptr) << v.name;
    EXPECT_EQ(protocol_vectors::FieldsText(f), v.fields) << v.name;
    ++m2h;
  }
  EXPECT_GE(m2h, 17);
}

}  // namespace
}  // namespace impasto::rig
