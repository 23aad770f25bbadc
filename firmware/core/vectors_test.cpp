// The golden command vectors of protocol/vectors/frames.txt fed byte for byte to the core:
// each must get exactly the reply the file lists (ACK, NAK:<reason> or a reply name) from a
// fresh controller that is identified and armed, with the vector's seq the next one the
// session expects (commands run only in sequence order, protocol/README.md).  IDENTIFY
// vectors go to a fresh controller that has no session yet.  Every vector sent twice gets
// its reply twice, byte for byte, and runs once.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/paths.h"
#include "firmware/core/core.h"
#include "firmware/core/mock_board.h"
#include "protocol/vectors/vectors.h"

namespace impasto::fw_test {
namespace {

using protocol_vectors::Vector;

// The seq before `seq` in the 1..65535 cycle (impasto_next_seq's inverse).
uint16_t PrevSeq(uint16_t seq) { return seq == 1 ? 65535 : static_cast<uint16_t>(seq - 1); }

std::string ReplyName(const impasto_frame& f) {
  const char* name = impasto_msg_name(f.msg_id);
  std::string got = name != nullptr ? name : "unknown id " + std::to_string(f.msg_id);
  if (f.msg_id == IMPASTO_MSG_NAK && f.payload_len >= 1) {
    got += ":" + std::to_string(f.payload[0]);
  }
  return got;
}

void Rx(fw_core* core, const std::vector<uint8_t>& bytes) {
  fw_core_rx(core, bytes.data(), static_cast<uint32_t>(bytes.size()), Board().now_ticks);
}

// Feeds the vector, returns (and takes) the bytes the core wrote back.
std::vector<uint8_t> Exchange(fw_core* core, const Vector& v) {
  Board().tx.clear();
  Rx(core, v.bytes);
  std::vector<uint8_t> out;
  out.swap(Board().tx);
  return out;
}

std::vector<impasto_frame> Frames(const std::vector<uint8_t>& bytes) {
  Board().tx = bytes;
  return TakeFrames();
}

void Fresh(fw_core* core) {
  Reset();
  fw_core_init(core, IMPASTO_BOARD_POSIX, IMPASTO_RESET_POWER_ON, Board().now_ticks);
  TakeFrames();  // STARTING
}

TEST(FirmwareVectors, EachCommandVectorGetsItsListedReplyOnce) {
  auto vectors = protocol_vectors::Load(SourceDir() / "protocol/vectors/frames.txt");
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  int checked = 0;
  for (const Vector& v : *vectors) {
    if (v.expect.empty() || v.msg_id == IMPASTO_MSG_IDENTIFY) continue;  // IDENTIFY: below
    SCOPED_TRACE(v.name + " (seq " + std::to_string(v.seq) + ")");
    ASSERT_GE(v.seq, 1);
    ASSERT_LE(v.seq, 65535);
    const uint16_t seq = static_cast<uint16_t>(v.seq);
    fw_core core;
    Fresh(&core);
    uint16_t start = PrevSeq(PrevSeq(seq));  // IDENTIFY at seq-2, HEARTBEAT at seq-1
    StartSession(&core, &start);
    ASSERT_EQ(start, seq);
    auto session = TakeFrames();
    ASSERT_EQ(session.size(), 2u);
    ASSERT_EQ(session[0].msg_id, IMPASTO_MSG_IDENTIFY_REPLY);
    ASSERT_EQ(session[1].msg_id, IMPASTO_MSG_CLOCK) << "the session's HEARTBEAT did not run";
    ASSERT_TRUE(core.session);
    ASSERT_TRUE(core.armed);
    ASSERT_EQ(core.expected_seq, seq);

    std::vector<uint8_t> first = Exchange(&core, v);
    size_t lamp_writes = Board().lamp_writes.size();
    uint16_t lamps = Board().lamps;
    auto frames = Frames(first);
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(frames[0].seq, seq);
    EXPECT_EQ(ReplyName(frames[0]), v.expect);
    EXPECT_EQ(Board().lamps & ~0x010u, 0u);  // only set_lamp_on may light lamp 4
    EXPECT_EQ(Board().trigger_rises, 0);
    EXPECT_EQ(core.expected_seq, impasto_next_seq(seq));

    // The host retransmits (its reply was lost): the same bytes again, nothing re-run.
    std::vector<uint8_t> again = Exchange(&core, v);
    EXPECT_EQ(again, first) << "a retransmitted command must get its cached reply";
    EXPECT_EQ(Board().lamp_writes.size(), lamp_writes) << "a retransmit ran again";
    EXPECT_EQ(Board().lamps, lamps);
    EXPECT_EQ(core.expected_seq, impasto_next_seq(seq));
    ++checked;
  }
  EXPECT_GE(checked, 20);
}

TEST(FirmwareVectors, IdentifyVectorsGetIdentifyReplyAndOnlyTheMatchingOneASession) {
  auto vectors = protocol_vectors::Load(SourceDir() / "protocol/vectors/frames.txt");
  ASSERT_TRUE(vectors.ok()) << vectors.error().ToString();
  int checked = 0;
  bool pinned_seen = false;
  for (const Vector& v : *vectors) {
    if (v.msg_id != IMPASTO_MSG_IDENTIFY || v.expect.empty()) continue;
    SCOPED_TRACE(v.name);
    const uint16_t seq = static_cast<uint16_t>(v.seq);
    fw_core core;
    Fresh(&core);
    auto parsed = Frames(v.bytes);
    ASSERT_EQ(parsed.size(), 1u);
    const impasto_frame& sent = parsed[0];
    impasto_msg_identify id;
    ASSERT_TRUE(impasto_decode_identify(sent.payload, sent.payload_len, &id));
    const bool matches = id.protocol_version == IMPASTO_PROTOCOL_VERSION &&
                         id.schema_hash == impasto_schema_hash();

    std::vector<uint8_t> first = Exchange(&core, v);
    auto frames = Frames(first);
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(frames[0].seq, seq);
    EXPECT_EQ(ReplyName(frames[0]), v.expect);
    impasto_msg_identify_reply r;
    ASSERT_TRUE(impasto_decode_identify_reply(frames[0].payload, frames[0].payload_len, &r));
    // The controller always tells the host what it is, matching or not.
    EXPECT_EQ(r.protocol_version, IMPASTO_PROTOCOL_VERSION);
    EXPECT_EQ(r.schema_hash, impasto_schema_hash());
    EXPECT_EQ(r.tick_hz, IMPASTO_TICK_HZ);
    EXPECT_EQ(r.lamp_count, IMPASTO_LAMP_COUNT);
    EXPECT_EQ(r.max_steps, IMPASTO_MAX_STEPS);
    EXPECT_EQ(r.board, IMPASTO_BOARD_POSIX);
    EXPECT_EQ(r.session_nonce, id.session_nonce);
    EXPECT_EQ(core.session, matches);
    EXPECT_FALSE(core.armed);  // a new session must heartbeat before it may light
    if (v.name == "identify") {
      pinned_seen = true;
      EXPECT_TRUE(core.session)
          << "the pinned identify vector no longer opens a session: messages.def changed "
             "since the vectors were made; run protocol/vectors/generate.py (and bump "
             "IMPASTO_PROTOCOL_VERSION if the change is incompatible)";
    }

    const uint16_t next = impasto_next_seq(seq);
    if (matches) {
      EXPECT_EQ(core.expected_seq, next);
      // The same IDENTIFY again (its reply was lost): the same reply, the session kept.
      uint16_t epoch = core.epoch;
      EXPECT_EQ(Exchange(&core, v), first);
      EXPECT_EQ(core.epoch, epoch);
      EXPECT_TRUE(core.session);
    }
    // Without a session the next command is refused; with one, it still needs a heartbeat.
    uint8_t p[IMPASTO_MAX_PAYLOAD];
    impasto_msg_set_lamp on{0, 1, 0};
    Send(&core, next, IMPASTO_MSG_SET_LAMP, p, impasto_encode_set_lamp(&on, p, sizeof p));
    auto refused = TakeFrames();
    ASSERT_EQ(refused.size(), 1u);
    EXPECT_EQ(refused[0].seq, next);
    EXPECT_EQ(ReplyName(refused[0]),
              "NAK:" + std::to_string(matches ? IMPASTO_NAK_NOT_ARMED
                                              : IMPASTO_NAK_SCHEMA_MISMATCH));
    EXPECT_EQ(Board().lamps, 0u);
    ++checked;
  }
  EXPECT_TRUE(pinned_seen) << "frames.txt has no 'identify' vector";
  EXPECT_GE(checked, 3);
}

}  // namespace
}  // namespace impasto::fw_test
