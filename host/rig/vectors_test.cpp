// The golden MCU-to-host vectors of protocol/vectors/frames.txt through the host's own
// decode path (DecodeEventFrame for events), field by field against the file.
#include <gtest/gtest.h>

#include "common/paths.h"
#include "protocol/vectors/vectors.h"
#include "rig/rig_client.h"

namespace impasto::rig {
namespace {

impasto_frame Deframe(const std::vector<uint8_t>& bytes) {
  impasto_deframer d;
  impasto_deframer_init(&d);
  impasto_frame f{};
  impasto_deframe_result r = IMPASTO_DEFRAME_PENDING;
  for (uint8_t b : bytes) r = impasto_deframer_push(&d, b, &f);
  EXPECT_EQ(r, IMPASTO_DEFRAME_OK);
  return f;
}

TEST(RigVectors, EventVectorsDecodeToTheirFields) {
  auto vectors = protocol_vectors::Load(SourceDir() / "protocol/vectors/frames.txt");
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  auto find = [&](const std::string& name) {
    for (const auto& v : *vectors) {
      if (v.name == name) return Deframe(v.bytes);
    }
    ADD_FAILURE() << "vector " << name << " missing";
    return impasto_frame{};
  };
  auto step = DecodeEventFrame(find("step_done"));
  ASSERT_TRUE(step.has_value());
  EXPECT_EQ(step->kind, RigEvent::Kind::kStepDone);
  EXPECT_EQ(step->event_seq, 5);
  EXPECT_EQ(step->step.step_index, 2);
  EXPECT_EQ(step->step.trigger_ticks, 1200000u);
  EXPECT_EQ(step->step.xsync_ticks, 1202000u);
  EXPECT_EQ(step->step.lamp_current_ma, 6250);
  auto shut = DecodeEventFrame(find("shutdown_heartbeat"));
  ASSERT_TRUE(shut.has_value());
  EXPECT_EQ(shut->kind, RigEvent::Kind::kShutdown);
  EXPECT_EQ(shut->shutdown.reason, IMPASTO_SHUTDOWN_HEARTBEAT_LOST);
  EXPECT_EQ(shut->shutdown.lamp_mask_before, 0x1FF);
  EXPECT_NE(DescribeEvent(*shut).find("host heartbeat lost"), std::string::npos);
  auto start = DecodeEventFrame(find("starting_watchdog"));
  ASSERT_TRUE(start.has_value());
  EXPECT_EQ(start->reset_cause, IMPASTO_RESET_WATCHDOG);
  auto done = DecodeEventFrame(find("sequence_done"));
  ASSERT_TRUE(done.has_value());
  EXPECT_EQ(done->steps_done, 9);
  // A reply is not an event.
  EXPECT_FALSE(DecodeEventFrame(find("ack")).has_value());
}

TEST(RigVectors, EveryMcuToHostVectorHasAKnownReplyOrEventId) {
  auto vectors = protocol_vectors::Load(SourceDir() / "protocol/vectors/frames.txt");
  ASSERT_TRUE(vectors.ok());
  int m2h = 0;
  for (const auto& v : *vectors) {
    if (v.msg_id < IMPASTO_MSG_ACK) continue;
    impasto_frame f = Deframe(v.bytes);
    EXPECT_NE(impasto_msg_name(f.msg_id), nullptr) << v.name;
    EXPECT_EQ(protocol_vectors::FieldsText(f), v.fields) << v.name;
    ++m2h;
  }
  EXPECT_GE(m2h, 7);
}

}  // namespace
}  // namespace impasto::rig
