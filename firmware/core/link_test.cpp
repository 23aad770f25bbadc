// Link semantics (protocol/README.md, "Link semantics") against the core: only the next
// expected seq runs, a retransmit gets its cached reply and never runs again, ABORT and a
// new session supersede everything sent before them, and the 16-bit seq wraps cleanly.
// Each test replays one of the failures measured on protocol v1.
#include <gtest/gtest.h>

#include <algorithm>

#include "firmware/core/core_fixture.h"

namespace impasto::fw_test {
namespace {

class LinkTest : public CoreTest {
 protected:
  void SetUp() override {
    CoreTest::SetUp();
    StartSession(&core_, &seq_);
    TakeFrames();
  }
  static size_t Encode(uint8_t lamp, bool on, uint8_t* p) {
    impasto_msg_set_lamp m{lamp, static_cast<uint8_t>(on), 0};
    return impasto_encode_set_lamp(&m, p, IMPASTO_MAX_PAYLOAD);
  }
  const impasto_frame* ReplyTo(const std::vector<impasto_frame>& frames, uint16_t seq) {
    for (const auto& f : frames) {
      if (f.seq == seq) {
        last_ = f;
        return &last_;
      }
    }
    return nullptr;
  }
  impasto_frame last_{};
};

// v1: ABORT (seq 12) acknowledged, then the late retransmit of SET_LAMP(4, on) (seq 11) lit
// lamp 4.  Now the ABORT runs at once and the skipped SET_LAMP can never run after it.
TEST_F(LinkTest, LateCommandAfterAbortNeverRuns) {
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  const uint16_t lost = seq_;               // SET_LAMP(4, on): lost on the way
  const uint16_t abort_seq = impasto_next_seq(lost);
  auto frames = SendAt(abort_seq, IMPASTO_MSG_ABORT, nullptr, 0);
  const impasto_frame* ack = ReplyTo(frames, abort_seq);
  ASSERT_NE(ack, nullptr) << "ABORT ahead of a gap must not wait for it";
  EXPECT_EQ(ack->msg_id, IMPASTO_MSG_ACK);
  // The late SET_LAMP arrives: refused as stale, nothing lit.
  frames = SendAt(lost, IMPASTO_MSG_SET_LAMP, p, Encode(4, true, p));
  const impasto_frame* r = ReplyTo(frames, lost);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(NakReason(*r), IMPASTO_NAK_STALE);
  EXPECT_EQ(Board().lamps, 0);
  // The ABORT's own retransmit is answered from the cache and the session goes on after it.
  frames = SendAt(abort_seq, IMPASTO_MSG_ABORT, nullptr, 0);
  ASSERT_NE(ReplyTo(frames, abort_seq), nullptr);
  seq_ = impasto_next_seq(abort_seq);
  EXPECT_EQ(SetLamp(1, true).msg_id, IMPASTO_MSG_ACK);
  EXPECT_EQ(Board().lamps, 0x002);
}

// v1: heartbeat replies evicted a RUN_SEQUENCE's cache entry during its retries and the
// sequence ran twice.  Now replies are cached by seq: within the host's window the RUN's
// retransmit gets its own reply, and past the cache it is stale, never re-run.
TEST_F(LinkTest, RetransmittedRunSequenceRunsOnceUnderHeartbeatLoad) {
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_load_step s{0, 0x001, 1, 100, 5, 0};
  ASSERT_EQ(Command(IMPASTO_MSG_LOAD_STEP, p, impasto_encode_load_step(&s, p, sizeof p)).msg_id,
            IMPASTO_MSG_ACK);
  impasto_msg_run_sequence run{1, 0};
  size_t run_len = impasto_encode_run_sequence(&run, p, sizeof p);
  const uint16_t run_seq = seq_;
  ASSERT_EQ(Command(IMPASTO_MSG_RUN_SEQUENCE, p, run_len).msg_id, IMPASTO_MSG_ACK);
  // Three heartbeats follow (the host's window is 4), while the RUN's ACK was lost.
  for (int i = 0; i < 3; ++i) Heartbeat();
  Advance(&core_, 20000);  // the one-step sequence finishes
  EXPECT_EQ(Board().trigger_rises, 1);
  auto frames = SendAt(run_seq, IMPASTO_MSG_RUN_SEQUENCE, p, run_len);
  const impasto_frame* r = ReplyTo(frames, run_seq);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->msg_id, IMPASTO_MSG_ACK);  // the cached ACK, byte for byte
  Advance(&core_, 20000);
  EXPECT_EQ(Board().trigger_rises, 1);  // not run again
  // Far past the cache (8 commands later) it is refused, still not re-run.
  for (int i = 0; i < 10; ++i) Heartbeat();
  frames = SendAt(run_seq, IMPASTO_MSG_RUN_SEQUENCE, p, run_len);
  r = ReplyTo(frames, run_seq);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(NakReason(*r), IMPASTO_NAK_STALE);
  Advance(&core_, 20000);
  EXPECT_EQ(Board().trigger_rises, 1);
}

// v1: with an 8-bit seq keyed only with the id, a new ABORT matched an old cached ACK and a
// lamp stayed lit.  Now a new ABORT 256 commands later is a new command and runs.
TEST_F(LinkTest, ANewAbortIsNeverMistakenForAnOldOne) {
  const uint16_t first_abort = seq_;
  ASSERT_EQ(Command(IMPASTO_MSG_ABORT, nullptr, 0).msg_id, IMPASTO_MSG_ACK);
  while (impasto_seq_diff(seq_, first_abort) < 255) Heartbeat();
  ASSERT_EQ(SetLamp(6, true).msg_id, IMPASTO_MSG_ACK);
  EXPECT_EQ(Board().lamps, 0x040);
  // The second ABORT's low byte equals the first's: what v1's 8-bit seq confused.
  EXPECT_EQ(static_cast<uint8_t>(seq_), static_cast<uint8_t>(first_abort));
  ASSERT_EQ(Command(IMPASTO_MSG_ABORT, nullptr, 0).msg_id, IMPASTO_MSG_ACK);
  EXPECT_EQ(Board().lamps, 0);
}

// A command ahead of a gap (the one before it was lost) is dropped unanswered and unrun;
// once the host re-sends from the gap both run, in order, once each.
TEST_F(LinkTest, CommandAheadOfAGapWaitsForTheGap) {
  uint8_t p1[IMPASTO_MAX_PAYLOAD], p2[IMPASTO_MAX_PAYLOAD];
  size_t n1 = Encode(2, true, p1), n2 = Encode(2, false, p2);
  const uint16_t a = seq_, b = impasto_next_seq(seq_);
  auto frames = SendAt(b, IMPASTO_MSG_SET_LAMP, p2, n2);  // the off arrives first
  EXPECT_EQ(ReplyTo(frames, b), nullptr);
  EXPECT_EQ(core_.rx_out_of_order, 1u);
  frames = SendAt(a, IMPASTO_MSG_SET_LAMP, p1, n1);
  ASSERT_NE(ReplyTo(frames, a), nullptr);
  EXPECT_EQ(Board().lamps, 0x004);  // ran on, not off-then-on
  frames = SendAt(b, IMPASTO_MSG_SET_LAMP, p2, n2);
  ASSERT_NE(ReplyTo(frames, b), nullptr);
  EXPECT_EQ(Board().lamps, 0);
  seq_ = impasto_next_seq(b);
  const uint16_t status_seq = seq_;
  EXPECT_EQ(Status().next_cmd_seq, impasto_next_seq(status_seq));
}

// A frame cut short (a reset mid-byte, a lost byte) is a bad frame; the next whole frame
// resynchronises at its delimiter.  A corrupted byte fails the CRC.  Neither is answered or
// executed, and the re-sent command runs once.
TEST_F(LinkTest, TruncatedAndCorruptedFramesAreNeverExecuted) {
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  size_t n = Encode(3, true, p);
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t len = impasto_frame_encode(seq_, IMPASTO_MSG_SET_LAMP, p, n, buf, sizeof buf);
  const uint32_t bad_before = core_.deframer.bad_frames;
  fw_core_rx(&core_, buf, static_cast<uint32_t>(len - 3), Board().now_ticks);  // cut short
  uint8_t corrupt[IMPASTO_MAX_ENCODED];
  std::copy(buf, buf + len, corrupt);
  corrupt[3] ^= 0x10;
  fw_core_rx(&core_, corrupt, static_cast<uint32_t>(len), Board().now_ticks);
  EXPECT_TRUE(TakeFrames().empty());
  EXPECT_EQ(Board().lamps, 0);
  EXPECT_GE(core_.deframer.bad_frames, bad_before + 1);
  fw_core_rx(&core_, buf, static_cast<uint32_t>(len), Board().now_ticks);  // the retransmit
  ASSERT_NE(ReplyTo(TakeFrames(), seq_), nullptr);
  EXPECT_EQ(Board().lamps, 0x008);
  fw_core_rx(&core_, buf, static_cast<uint32_t>(len), Board().now_ticks);  // and a duplicate
  TakeFrames();
  EXPECT_EQ(std::count(Board().lamp_writes.begin(), Board().lamp_writes.end(), 0x008), 1);
}

// The 16-bit sequence wraps 65535 -> 1 (0 is the events' seq): commands across the wrap
// run in order, a retransmit from before the wrap still finds its cached reply.
TEST_F(LinkTest, SequenceWrapsWithoutLosingOrDuplicating) {
  Reset();
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_POWER_ON, Board().now_ticks);
  seq_ = 65533;
  StartSession(&core_, &seq_);  // IDENTIFY 65533, HEARTBEAT 65534
  TakeFrames();
  EXPECT_EQ(seq_, 65535);
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  size_t n = Encode(0, true, p);
  ASSERT_EQ(Command(IMPASTO_MSG_SET_LAMP, p, n).msg_id, IMPASTO_MSG_ACK);  // 65535
  EXPECT_EQ(seq_, 1);
  ASSERT_EQ(SetLamp(1, true).msg_id, IMPASTO_MSG_ACK);  // seq 1
  ASSERT_EQ(SetLamp(0, false).msg_id, IMPASTO_MSG_ACK);  // seq 2
  EXPECT_EQ(Board().lamps, 0x002);
  auto frames = SendAt(65535, IMPASTO_MSG_SET_LAMP, p, n);  // late duplicate of 65535
  const impasto_frame* r = ReplyTo(frames, 65535);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->msg_id, IMPASTO_MSG_ACK);
  EXPECT_EQ(Board().lamps, 0x002);  // lamp 0 stays off: not re-run
  EXPECT_EQ(Status().next_cmd_seq, 4);
}

// A new IDENTIFY (another nonce: a new owner, a restarted daemon) darkens what the old
// session lit and makes its commands stale; the same IDENTIFY retransmitted does neither.
TEST_F(LinkTest, NewSessionSupersedesTheOldOneButARetransmittedIdentifyDoesNot) {
  ASSERT_EQ(SetLamp(5, true).msg_id, IMPASTO_MSG_ACK);
  const uint16_t old_seq = seq_;  // the old session's next command, never sent yet
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_identify id{IMPASTO_PROTOCOL_VERSION, impasto_schema_hash(), 0xABCDu, 0};
  size_t n = impasto_encode_identify(&id, p, sizeof p);
  const uint16_t id_seq = static_cast<uint16_t>(old_seq + 5);  // the host's next seqs
  auto frames = SendAt(id_seq, IMPASTO_MSG_IDENTIFY, p, n);
  ASSERT_NE(ReplyTo(frames, id_seq), nullptr);
  EXPECT_EQ(Board().lamps, 0);
  const uint16_t epoch = core_.epoch;
  frames = SendAt(id_seq, IMPASTO_MSG_IDENTIFY, p, n);  // its reply was lost
  ASSERT_NE(ReplyTo(frames, id_seq), nullptr);
  EXPECT_EQ(core_.epoch, epoch);  // same session
  uint8_t q[IMPASTO_MAX_PAYLOAD];
  frames = SendAt(old_seq, IMPASTO_MSG_SET_LAMP, q, Encode(5, true, q));
  ASSERT_NE(ReplyTo(frames, old_seq), nullptr);
  EXPECT_EQ(NakReason(last_), IMPASTO_NAK_STALE);
  EXPECT_EQ(Board().lamps, 0);
  seq_ = impasto_next_seq(id_seq);
  EXPECT_EQ(NakReason(SetLamp(5, true)), IMPASTO_NAK_NOT_ARMED);  // a new owner arms anew
}

// While the host refills a gap, heartbeats behind it are dropped; they still prove the host
// alive, so a lossy link does not trip the heartbeat rule with a lamp lit.
TEST_F(LinkTest, HeartbeatsAheadOfAGapStillProveTheHostAlive) {
  ASSERT_EQ(SetLamp(7, true).msg_id, IMPASTO_MSG_ACK);
  seq_ = impasto_next_seq(seq_);  // one command lost for good: a gap
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  for (int i = 0; i < 6; ++i) {
    Advance(&core_, 250000, 1000);
    impasto_msg_heartbeat hb{static_cast<uint32_t>(i), 0};
    SendAt(seq_, IMPASTO_MSG_HEARTBEAT, p, impasto_encode_heartbeat(&hb, p, sizeof p));
    seq_ = impasto_next_seq(seq_);
  }
  EXPECT_EQ(fw_core_state(&core_), IMPASTO_STATE_MANUAL);
  EXPECT_EQ(Board().lamps, 0x080);
  // With no heartbeat at all the lamp is cut off within the 1 s rule.
  Advance(&core_, FW_HEARTBEAT_PERIOD_MS * FW_HEARTBEAT_MISSES * 1000u + 2000u, 1000);
  EXPECT_EQ(Board().lamps, 0);
  EXPECT_EQ(ShutdownEvent(TakeFrames()).reason, IMPASTO_SHUTDOWN_HEARTBEAT_LOST);
}

// Outside a session only IDENTIFY, GET_STATUS and ABORT are answered; ABORT darkens.
TEST_F(LinkTest, WithoutASessionOnlyDarknessAndStatusAreServed) {
  Reset();
  fw_core_init(&core_, IMPASTO_BOARD_POSIX, IMPASTO_RESET_POWER_ON, Board().now_ticks);
  TakeFrames();
  auto frames = SendAt(9, IMPASTO_MSG_ABORT, nullptr, 0);
  ASSERT_NE(ReplyTo(frames, 9), nullptr);
  EXPECT_EQ(last_.msg_id, IMPASTO_MSG_ACK);
  frames = SendAt(10, IMPASTO_MSG_GET_STATUS, nullptr, 0);
  ASSERT_NE(ReplyTo(frames, 10), nullptr);
  EXPECT_EQ(last_.msg_id, IMPASTO_MSG_STATUS);
  impasto_msg_heartbeat hb{1, 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  frames = SendAt(11, IMPASTO_MSG_HEARTBEAT, p, impasto_encode_heartbeat(&hb, p, sizeof p));
  ASSERT_NE(ReplyTo(frames, 11), nullptr);
  EXPECT_EQ(NakReason(last_), IMPASTO_NAK_SCHEMA_MISMATCH);
  EXPECT_FALSE(core_.armed);
}

}  // namespace
}  // namespace impasto::fw_test
