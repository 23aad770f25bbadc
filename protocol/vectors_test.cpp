// The golden vectors of protocol/vectors/ (made by generate.py from messages.def, Python's
// binascii CRC and its own COBS): this library must decode each to the listed seq, id and
// fields and re-encode the fields to the identical bytes; the schema must still hash to the
// value the vectors were made from; every message of the schema must have a vector.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "common/paths.h"
#include "protocol/frame.h"
#include "protocol/messages.h"
#include "protocol/vectors/vectors.h"

namespace {

using impasto::protocol_vectors::FieldsText;
using impasto::protocol_vectors::Load;
using impasto::protocol_vectors::LoadSchemaPin;
using impasto::protocol_vectors::Vector;

std::filesystem::path FramesPath() { return impasto::SourceDir() / "protocol/vectors/frames.txt"; }

std::string Hex32(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

impasto_deframe_result Deframe(const std::vector<uint8_t>& bytes, impasto_frame* f) {
  impasto_deframer d;
  impasto_deframer_init(&d);
  impasto_deframe_result r = IMPASTO_DEFRAME_PENDING;
  for (uint8_t b : bytes) r = impasto_deframer_push(&d, b, f);
  return r;
}

TEST(Vectors, SchemaHashAndVersionAreThoseTheVectorsWereMadeFrom) {
  auto pin = LoadSchemaPin(FramesPath());
  ASSERT_TRUE(pin.ok()) << pin.error().ToString();
  EXPECT_EQ(impasto_schema_hash(), pin->schema_hash)
      << "protocol/messages.def changed (schema hash " << Hex32(impasto_schema_hash())
      << ", the vectors pin " << Hex32(pin->schema_hash) << "): update the vectors in "
      << "protocol/vectors/generate.py to the new schema, run it from protocol/vectors/, and "
      << "bump IMPASTO_PROTOCOL_VERSION (and PROTOCOL_VERSION in generate.py) if the change "
      << "is incompatible (anything but a new message).  The schema text is:\n"
      << impasto_schema_text();
  EXPECT_EQ(static_cast<int>(IMPASTO_PROTOCOL_VERSION), pin->protocol_version)
      << "IMPASTO_PROTOCOL_VERSION differs from the vectors' protocol_version: set "
      << "PROTOCOL_VERSION in protocol/vectors/generate.py and run it";
}

TEST(Vectors, IdentifyVectorCarriesThePinnedHashAndVersion) {
  auto pin = LoadSchemaPin(FramesPath());
  auto vectors = Load(FramesPath());
  ASSERT_TRUE(pin.ok() && vectors.ok());
  int identify = 0;
  int reply = 0;
  for (const Vector& v : *vectors) {
    impasto_frame f{};
    ASSERT_EQ(Deframe(v.bytes, &f), IMPASTO_DEFRAME_OK) << v.name;
    if (v.name == "identify") {
      impasto_msg_identify m;
      ASSERT_TRUE(impasto_decode_identify(f.payload, f.payload_len, &m));
      EXPECT_EQ(m.schema_hash, pin->schema_hash);
      EXPECT_EQ(m.protocol_version, pin->protocol_version);
      EXPECT_EQ(v.expect, "IDENTIFY_REPLY");
      ++identify;
    } else if (v.name == "identify_reply") {
      impasto_msg_identify_reply m;
      ASSERT_TRUE(impasto_decode_identify_reply(f.payload, f.payload_len, &m));
      EXPECT_EQ(m.schema_hash, pin->schema_hash);
      EXPECT_EQ(m.protocol_version, pin->protocol_version);
      ++reply;
    }
  }
  EXPECT_EQ(identify, 1);
  EXPECT_EQ(reply, 1);
}

TEST(Vectors, EveryMessageOfTheSchemaHasAVector) {
  auto vectors = Load(FramesPath());
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  std::map<int, int> count;
  for (const Vector& v : *vectors) {
    // A reply id sent as a command (to see it refused) does not cover the reply.
    bool as_command = v.msg_id >= IMPASTO_MSG_ACK && !v.expect.empty();
    // Neither does a deliberately malformed payload.
    if (!as_command && v.fields != "?") count[v.msg_id]++;
  }
  int messages = 0;
  for (int id = 0; id < 256; ++id) {
    const char* name = impasto_msg_name(static_cast<uint8_t>(id));
    if (name == nullptr) continue;
    ++messages;
    EXPECT_GE(count[id], 1) << name << " (0x" << std::hex << id
                            << ") has no vector: add one to protocol/vectors/generate.py";
  }
  EXPECT_EQ(messages, 20);  // 10 commands, 6 replies, 4 events in protocol v2
}

TEST(Vectors, CommandsCarryBigSequenceNumbers) {
  auto vectors = Load(FramesPath());
  ASSERT_TRUE(vectors.ok());
  std::set<int> seqs;
  for (const Vector& v : *vectors) {
    if (!v.expect.empty()) seqs.insert(v.seq);
  }
  EXPECT_TRUE(seqs.count(65535)) << "no command at the last seq";
  EXPECT_TRUE(seqs.count(1)) << "no command at the first seq";
  EXPECT_GT(*seqs.rbegin(), 255);
  EXPECT_TRUE(seqs.count(256)) << "no command whose seq has a zero low byte";
  EXPECT_FALSE(seqs.count(0)) << "seq 0 is for events";
}

TEST(Vectors, EveryGoodFrameDecodesToItsFieldsAndReencodesIdentically) {
  auto vectors = Load(FramesPath());
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  ASSERT_GE(vectors->size(), 40u);
  for (const Vector& v : *vectors) {
    SCOPED_TRACE(v.name);
    impasto_frame f{};
    ASSERT_EQ(Deframe(v.bytes, &f), IMPASTO_DEFRAME_OK);
    EXPECT_EQ(f.seq, v.seq);
    EXPECT_EQ(f.msg_id, v.msg_id);
    if (impasto_msg_name(f.msg_id) == nullptr) {
      EXPECT_EQ(v.fields, "-");  // unknown id: frame-level only
    } else {
      EXPECT_EQ(FieldsText(f), v.fields);  // "?" for the deliberately malformed ones
      if (v.fields == "?") {
        EXPECT_NE(static_cast<int>(f.payload_len), impasto_msg_payload_size(f.msg_id));
      }
    }
    uint8_t out[IMPASTO_MAX_ENCODED];
    size_t n = impasto_frame_encode(f.seq, f.msg_id, f.payload, f.payload_len, out, sizeof out);
    EXPECT_EQ(std::vector<uint8_t>(out, out + n), v.bytes);
  }
}

TEST(Vectors, EveryBadFrameGetsItsVerdict) {
  auto vectors = Load(impasto::SourceDir() / "protocol/vectors/bad_frames.txt");
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  ASSERT_GE(vectors->size(), 6u);
  const std::map<std::string, impasto_deframe_result> names = {
      {"BAD_CRC", IMPASTO_DEFRAME_BAD_CRC}, {"TOO_SHORT", IMPASTO_DEFRAME_TOO_SHORT},
      {"BAD_COBS", IMPASTO_DEFRAME_BAD_COBS}, {"TOO_LONG", IMPASTO_DEFRAME_TOO_LONG}};
  for (const Vector& v : *vectors) {
    SCOPED_TRACE(v.name);
    impasto_frame f{};
    ASSERT_TRUE(names.count(v.expect)) << v.expect;
    EXPECT_EQ(Deframe(v.bytes, &f), names.at(v.expect));
  }
  // The oversized frame the file leaves to the tests: one byte more than the longest frame
  // (IMPASTO_MAX_ENCODED counts the delimiter) before the delimiter.
  std::vector<uint8_t> too_long(IMPASTO_MAX_ENCODED + 1, 0x55);
  too_long.back() = 0x00;
  impasto_frame f{};
  EXPECT_EQ(Deframe(too_long, &f), IMPASTO_DEFRAME_TOO_LONG);
}

}  // namespace
