// The golden command vectors of protocol/vectors/frames.txt fed byte for byte to the core:
// each must get exactly the reply the file lists (ACK, NAK:<reason> or a reply name).
#include <gtest/gtest.h>

#include <string>

#include "common/paths.h"
#include "firmware/core/core.h"
#include "firmware/core/mock_board.h"
#include "protocol/vectors/vectors.h"

namespace impasto::fw_test {
namespace {

TEST(FirmwareVectors, EachCommandVectorGetsItsListedReply) {
  auto vectors = protocol_vectors::Load(SourceDir() / "protocol/vectors/frames.txt");
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  int checked = 0;
  for (const auto& v : *vectors) {
    if (v.expect.empty()) continue;
    SCOPED_TRACE(v.name);
    Reset();
    fw_core core;
    fw_core_init(&core, IMPASTO_BOARD_POSIX, IMPASTO_RESET_POWER_ON, Board().now_ticks);
    uint8_t seq = 100;  // away from the vectors' own sequence numbers
    StartSession(&core, &seq);
    TakeFrames();
    fw_core_rx(&core, v.bytes.data(), static_cast<uint32_t>(v.bytes.size()), Board().now_ticks);
    auto frames = TakeFrames();
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(frames[0].seq, v.seq);
    std::string got = impasto_msg_name(frames[0].msg_id);
    if (frames[0].msg_id == IMPASTO_MSG_NAK) got += ":" + std::to_string(frames[0].payload[0]);
    EXPECT_EQ(got, v.expect);
    EXPECT_EQ(Board().lamps & ~0x010u, 0u);  // only set_lamp_on may light lamp 4
    ++checked;
  }
  EXPECT_GE(checked, 10);
}

}  // namespace
}  // namespace impasto::fw_test
