// The golden vectors of protocol/vectors/ (made by generate.py from Python's binascii CRC
// and its own COBS): this library must decode each to the listed seq, id and fields, and
// re-encode the fields to the identical bytes.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "common/paths.h"
#include "protocol/frame.h"
#include "protocol/messages.h"
#include "protocol/vectors/vectors.h"

namespace {

using impasto::protocol_vectors::FieldsText;
using impasto::protocol_vectors::Load;

TEST(Vectors, EveryGoodFrameDecodesToItsFieldsAndReencodesIdentically) {
  auto vectors = Load(impasto::SourceDir() / "protocol/vectors/frames.txt");
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  ASSERT_GE(vectors->size(), 15u);
  for (const auto& v : *vectors) {
    SCOPED_TRACE(v.name);
    impasto_deframer d;
    impasto_deframer_init(&d);
    impasto_frame f{};
    impasto_deframe_result r = IMPASTO_DEFRAME_PENDING;
    for (uint8_t b : v.bytes) r = impasto_deframer_push(&d, b, &f);
    ASSERT_EQ(r, IMPASTO_DEFRAME_OK);
    EXPECT_EQ(f.seq, v.seq);
    EXPECT_EQ(f.msg_id, v.msg_id);
    if (impasto_msg_name(f.msg_id) == nullptr) continue;  // unknown id: frame-level only
    EXPECT_EQ(FieldsText(f), v.fields);
    uint8_t out[IMPASTO_MAX_ENCODED];
    size_t n = impasto_frame_encode(f.seq, f.msg_id, f.payload, f.payload_len, out, sizeof out);
    EXPECT_EQ(std::vector<uint8_t>(out, out + n), v.bytes);
  }
}

TEST(Vectors, EveryBadFrameGetsItsVerdict) {
  auto vectors = Load(impasto::SourceDir() / "protocol/vectors/bad_frames.txt");
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  ASSERT_GE(vectors->size(), 4u);
  const std::map<std::string, impasto_deframe_result> names = {
      {"BAD_CRC", IMPASTO_DEFRAME_BAD_CRC}, {"TOO_SHORT", IMPASTO_DEFRAME_TOO_SHORT},
      {"BAD_COBS", IMPASTO_DEFRAME_BAD_COBS}, {"TOO_LONG", IMPASTO_DEFRAME_TOO_LONG}};
  for (const auto& v : *vectors) {
    SCOPED_TRACE(v.name);
    impasto_deframer d;
    impasto_deframer_init(&d);
    impasto_frame f{};
    impasto_deframe_result r = IMPASTO_DEFRAME_PENDING;
    for (uint8_t b : v.bytes) r = impasto_deframer_push(&d, b, &f);
    ASSERT_TRUE(names.count(v.expect)) << v.expect;
    EXPECT_EQ(r, names.at(v.expect));
  }
}

}  // namespace
