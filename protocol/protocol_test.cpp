// CRC, COBS, framing and schema checked against outside references: the CRC catalogue's
// check value, the COBS paper's / Wikipedia's worked examples, and hand-computed layouts.
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "protocol/cobs.h"
#include "protocol/crc16.h"
#include "protocol/frame.h"
#include "protocol/messages.h"

namespace {

using Bytes = std::vector<uint8_t>;

TEST(Crc16, MatchesTheCatalogueCheckValue) {
  const char* check = "123456789";
  // reveng CRC catalogue, CRC-16/IBM-3740 (CCITT-FALSE): check=0x29b1. Exact.
  EXPECT_EQ(impasto_crc16(reinterpret_cast<const uint8_t*>(check), 9), 0x29B1);
  EXPECT_EQ(impasto_crc16(nullptr, 0), 0xFFFF);  // init value, no data
}

TEST(Fnv1a, MatchesThePublishedTestVectors) {
  // Landon Curt Noll's FNV test suite: FNV-1a 32 of "" and "a". Exact.
  EXPECT_EQ(impasto_fnv1a32(""), 0x811C9DC5u);
  EXPECT_EQ(impasto_fnv1a32("a"), 0xE40C292Cu);
}

Bytes Encode(const Bytes& in) {
  Bytes out(IMPASTO_COBS_MAX_ENCODED(in.size()));
  size_t n = impasto_cobs_encode(in.data(), in.size(), out.data(), out.size());
  out.resize(n);
  return out;
}

Bytes Range(int first, int last) {
  Bytes b;
  for (int v = first; v <= last; ++v) b.push_back(static_cast<uint8_t>(v));
  return b;
}

TEST(Cobs, EncodesTheWikipediaExamples) {
  // en.wikipedia.org/wiki/Consistent_Overhead_Byte_Stuffing, "Encoding examples" 1-6, 7, 9.
  EXPECT_EQ(Encode({0x00}), (Bytes{0x01, 0x01}));
  EXPECT_EQ(Encode({0x00, 0x00}), (Bytes{0x01, 0x01, 0x01}));
  EXPECT_EQ(Encode({0x00, 0x11, 0x00}), (Bytes{0x01, 0x02, 0x11, 0x01}));
  EXPECT_EQ(Encode({0x11, 0x22, 0x00, 0x33}), (Bytes{0x03, 0x11, 0x22, 0x02, 0x33}));
  EXPECT_EQ(Encode({0x11, 0x22, 0x33, 0x44}), (Bytes{0x05, 0x11, 0x22, 0x33, 0x44}));
  EXPECT_EQ(Encode({0x11, 0x00, 0x00, 0x00}), (Bytes{0x02, 0x11, 0x01, 0x01, 0x01}));
  Bytes seven = {0xFF};
  Bytes r = Range(0x01, 0xFE);
  seven.insert(seven.end(), r.begin(), r.end());
  EXPECT_EQ(Encode(Range(0x01, 0xFE)), seven);
  Bytes nine = seven;
  nine.push_back(0x02);
  nine.push_back(0xFF);
  EXPECT_EQ(Encode(Range(0x01, 0xFF)), nine);
}

TEST(Cobs, DecodeInvertsEncodeAndRejectsGarbage) {
  for (const Bytes& in : {Bytes{}, Bytes{0}, Range(0, 255), Range(1, 254), Bytes{7, 0, 0, 9}}) {
    Bytes enc = Encode(in);
    Bytes dec(in.size() + 1);
    long n = impasto_cobs_decode(enc.data(), enc.size(), dec.data(), dec.size());
    ASSERT_EQ(n, static_cast<long>(in.size()));
    dec.resize(static_cast<size_t>(n));
    EXPECT_EQ(dec, in);
  }
  uint8_t out[8];
  const uint8_t zero_inside[] = {0x03, 0x11, 0x00};
  EXPECT_EQ(impasto_cobs_decode(zero_inside, 3, out, sizeof out), -1);
  const uint8_t runs_past_end[] = {0x05, 0x11};
  EXPECT_EQ(impasto_cobs_decode(runs_past_end, 2, out, sizeof out), -1);
}

// The decoder writes no byte past `cap`: a buffer exactly the decoded size is enough, one
// byte less is an error, and the byte after the buffer is never touched (a canary).  Both
// kinds of output byte are checked: a copied one and the zero a block code stands for.
TEST(Cobs, DecoderNeverWritesPastItsCapacity) {
  for (const Bytes& in : {Bytes{1, 2, 3, 4}, Bytes{1, 2, 0, 3}, Bytes{5, 0}, Range(1, 254)}) {
    const Bytes enc = Encode(in);
    Bytes exact(in.size() + 1, 0xA5);
    EXPECT_EQ(impasto_cobs_decode(enc.data(), enc.size(), exact.data(), in.size()),
              static_cast<long>(in.size()));
    EXPECT_EQ(exact.back(), 0xA5);
    for (size_t cap = 0; cap < in.size(); ++cap) {
      Bytes out(cap + 1, 0xA5);
      EXPECT_EQ(impasto_cobs_decode(enc.data(), enc.size(), out.data(), cap), -1)
          << "input of " << in.size() << " bytes into " << cap;
      EXPECT_EQ(out[cap], 0xA5) << "wrote past a capacity of " << cap;
    }
  }
}

TEST(Cobs, EncoderRefusesABufferOneByteTooSmall) {
  const Bytes in = Range(1, 254);
  Bytes out(IMPASTO_COBS_MAX_ENCODED(in.size()));
  EXPECT_EQ(impasto_cobs_encode(in.data(), in.size(), out.data(), out.size() - 1), 0u);
}

TEST(Frame, EncoderRefusesAPayloadOverTheMaximum) {
  uint8_t payload[IMPASTO_MAX_PAYLOAD + 1] = {};
  uint8_t out[IMPASTO_MAX_ENCODED + 8];
  EXPECT_GT(impasto_frame_encode(1, 1, payload, IMPASTO_MAX_PAYLOAD, out, sizeof out), 0u);
  EXPECT_EQ(impasto_frame_encode(1, 1, payload, IMPASTO_MAX_PAYLOAD + 1, out, sizeof out), 0u);
}

TEST(Frame, RoundTripsAndResynchronisesAfterGarbage) {
  uint8_t payload[3] = {0x00, 0x42, 0x00};
  // 9: a zero high byte; 0x1234 and 65535: beyond a u8 seq; 256: a zero low byte.
  for (uint16_t seq : {uint16_t{9}, uint16_t{0x1234}, uint16_t{65535}, uint16_t{256}}) {
    SCOPED_TRACE(seq);
    uint8_t buf[IMPASTO_MAX_ENCODED];
    size_t n = impasto_frame_encode(seq, 0x04, payload, 3, buf, sizeof buf);
    ASSERT_EQ(n, 3u + IMPASTO_FRAME_OVERHEAD + 2u);  // + COBS code byte + delimiter
    EXPECT_EQ(buf[n - 1], 0x00);
    for (size_t i = 0; i + 1 < n; ++i) EXPECT_NE(buf[i], 0x00) << i;
    impasto_deframer d;
    impasto_deframer_init(&d);
    impasto_frame f;
    // Garbage then the frame: the garbage costs one bad frame, the frame still arrives.
    for (uint8_t b : {0x13, 0x37, 0x00}) impasto_deframer_push(&d, b, &f);
    EXPECT_EQ(d.bad_frames, 1u);
    impasto_deframe_result last = IMPASTO_DEFRAME_PENDING;
    for (size_t i = 0; i < n; ++i) last = impasto_deframer_push(&d, buf[i], &f);
    ASSERT_EQ(last, IMPASTO_DEFRAME_OK);
    EXPECT_EQ(f.seq, seq);
    EXPECT_EQ(f.msg_id, 0x04);
    ASSERT_EQ(f.payload_len, 3);
    EXPECT_EQ(0, std::memcmp(f.payload, payload, 3));
  }
}

TEST(Frame, HeaderIsSeqLittleEndianThenIdAndCrcCoversAll) {
  // seq 0x1234, id 0x05, payload {0xAB}: raw 34 12 05 AB crc_lo crc_hi, no zero, so COBS is
  // one code byte (7) in front.  CRC over 34 12 05 AB, computed with this library's CRC
  // (checked against the catalogue above).
  const uint8_t body[] = {0x34, 0x12, 0x05, 0xAB};
  uint16_t crc = impasto_crc16(body, 4);
  ASSERT_NE(crc & 0xFF, 0);
  ASSERT_NE(crc >> 8, 0);
  uint8_t buf[IMPASTO_MAX_ENCODED];
  const uint8_t payload[] = {0xAB};
  size_t n = impasto_frame_encode(0x1234, 0x05, payload, 1, buf, sizeof buf);
  const Bytes want = {0x07, 0x34, 0x12, 0x05, 0xAB, static_cast<uint8_t>(crc & 0xFF),
                      static_cast<uint8_t>(crc >> 8), 0x00};
  EXPECT_EQ(Bytes(buf, buf + n), want);
}

TEST(Frame, TheLongestFrameFitsTheDeframer) {
  uint8_t payload[IMPASTO_MAX_PAYLOAD];
  for (size_t i = 0; i < sizeof payload; ++i) payload[i] = static_cast<uint8_t>(i + 1);
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t n = impasto_frame_encode(65535, 0x44, payload, sizeof payload, buf, sizeof buf);
  ASSERT_EQ(n, static_cast<size_t>(IMPASTO_MAX_ENCODED));  // 69 raw + 1 code + delimiter
  impasto_deframer d;
  impasto_deframer_init(&d);
  impasto_frame f;
  impasto_deframe_result r = IMPASTO_DEFRAME_PENDING;
  for (size_t i = 0; i < n; ++i) r = impasto_deframer_push(&d, buf[i], &f);
  ASSERT_EQ(r, IMPASTO_DEFRAME_OK);
  EXPECT_EQ(f.seq, 65535);
  EXPECT_EQ(f.payload_len, IMPASTO_MAX_PAYLOAD);
  EXPECT_EQ(impasto_frame_encode(65535, 0x44, payload, sizeof payload, buf, n - 1), 0u);
}

TEST(Frame, FlagsBadCrcTruncationAndOversize) {
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t n = impasto_frame_encode(1, 0x02, nullptr, 0, buf, sizeof buf);
  impasto_deframer d;
  impasto_frame f;
  auto feed = [&](const uint8_t* p, size_t len) {
    impasto_deframe_result r = IMPASTO_DEFRAME_PENDING;
    for (size_t i = 0; i < len; ++i) r = impasto_deframer_push(&d, p[i], &f);
    return r;
  };
  impasto_deframer_init(&d);
  uint8_t corrupt[IMPASTO_MAX_ENCODED];
  std::memcpy(corrupt, buf, n);
  // raw 01 00 02 crc crc encodes as 02 01 | 04 02 crc crc | 00: buf[3] is the msg id.
  ASSERT_EQ(buf[3], 0x02);
  corrupt[3] ^= 0x01;  // flips one bit of the msg id: CRC must catch it
  EXPECT_EQ(feed(corrupt, n), IMPASTO_DEFRAME_BAD_CRC);
  const uint8_t short_frame[] = {0x02, 0x01, 0x00};
  EXPECT_EQ(feed(short_frame, 3), IMPASTO_DEFRAME_TOO_SHORT);
  // Four raw bytes with a good CRC (a v1 header's size) are one short of the v2 minimum.
  const uint8_t four[] = {0x01, 0x02};
  uint16_t crc4 = impasto_crc16(four, 2);
  const uint8_t four_raw[] = {0x01, 0x02, static_cast<uint8_t>(crc4 & 0xFF),
                              static_cast<uint8_t>(crc4 >> 8)};
  Bytes four_wire = Encode(Bytes(four_raw, four_raw + 4));
  four_wire.push_back(0x00);
  EXPECT_EQ(feed(four_wire.data(), four_wire.size()), IMPASTO_DEFRAME_TOO_SHORT);
  std::vector<uint8_t> huge(500, 0x55);
  huge.push_back(0x00);
  EXPECT_EQ(feed(huge.data(), huge.size()), IMPASTO_DEFRAME_TOO_LONG);
  EXPECT_EQ(feed(buf, n), IMPASTO_DEFRAME_OK);  // and recovers at once
  EXPECT_EQ(d.bad_frames, 4u);
  EXPECT_EQ(d.good_frames, 1u);
  uint8_t too_big[IMPASTO_MAX_PAYLOAD + 1] = {};
  EXPECT_EQ(impasto_frame_encode(1, 2, too_big, sizeof too_big, buf, sizeof buf), 0u);
}

TEST(Schema, LayoutIsLittleEndianAndExactLength) {
  impasto_msg_load_step m{3, 0x0102, 0x0304, 0x05060708u, 0x090A, 0};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  ASSERT_EQ(impasto_encode_load_step(&m, p, sizeof p), 11u);  // 1+2+2+4+2
  const uint8_t want[] = {3, 0x02, 0x01, 0x04, 0x03, 0x08, 0x07, 0x06, 0x05, 0x0A, 0x09};
  EXPECT_EQ(0, std::memcmp(p, want, sizeof want));
  impasto_msg_load_step back;
  EXPECT_TRUE(impasto_decode_load_step(p, 11, &back));
  EXPECT_EQ(back.trigger_pulse_us, 0x05060708u);
  EXPECT_FALSE(impasto_decode_load_step(p, 10, &back));  // truncated
  EXPECT_FALSE(impasto_decode_load_step(p, 12, &back));  // oversized
  EXPECT_EQ(impasto_msg_payload_size(IMPASTO_MSG_STEP_DONE), 2 + 1 + 2 + 4 * 5 + 2 + 1);
  EXPECT_EQ(impasto_msg_payload_size(IMPASTO_MSG_SET_DOSE_LIMIT), 1 + 4 * 3);
  EXPECT_EQ(impasto_msg_payload_size(IMPASTO_MSG_IDENTIFY), 2 + 4 + 4);
  EXPECT_EQ(impasto_msg_payload_size(0x3A), -1);
  EXPECT_STREQ(impasto_msg_name(IMPASTO_MSG_SHUTDOWN), "SHUTDOWN");
  EXPECT_EQ(impasto_msg_name(0xEE), nullptr);
  for (int id = 0; id < 256; ++id) {  // every payload fits a frame
    EXPECT_LE(impasto_msg_payload_size(static_cast<uint8_t>(id)), int(IMPASTO_MAX_PAYLOAD));
  }
}

TEST(Schema, HashCoversEveryFieldName) {
  std::string text = impasto_schema_text();
  EXPECT_NE(text.find("LOAD_STEP 0x05 H2M: u8 step_index index; u16 lamp_mask mask;"),
            std::string::npos) << text;
  EXPECT_NE(text.find("u32 trigger_pulse_us us;"), std::string::npos);
  EXPECT_NE(text.find("SET_DOSE_LIMIT 0x0A H2M: u8 lamp_index index; u32 window_limit_ms ms;"),
            std::string::npos);
  EXPECT_NE(text.find("GET_STATUS 0x03 H2M:\n"), std::string::npos);  // field-less
  EXPECT_EQ(impasto_schema_hash(), impasto_fnv1a32(text.c_str()));
  text[text.size() / 2] ^= 1;  // any edit changes the hash
  EXPECT_NE(impasto_schema_hash(), impasto_fnv1a32(text.c_str()));
  // The value itself is pinned by the vectors (vectors_test.cpp), from generate.py's own
  // rendering of messages.def.
}

// Sequence numbers run 1..65535 and skip 0; the distance is taken in that 65535-long cycle
// (frame.h).  Closed forms, not a reimplementation.
TEST(Seq, NextWrapsFrom65535To1AndSkipsZero) {
  EXPECT_EQ(impasto_next_seq(1), 2);
  EXPECT_EQ(impasto_next_seq(255), 256);  // no u8 wrap any more
  EXPECT_EQ(impasto_next_seq(0x1234), 0x1235);
  EXPECT_EQ(impasto_next_seq(65534), 65535);
  EXPECT_EQ(impasto_next_seq(65535), 1);
  // 65535 steps visit every nonzero seq once and come back.
  std::vector<bool> seen(65536, false);
  uint16_t s = 1;
  for (int i = 0; i < 65535; ++i) {
    ASSERT_NE(s, 0);
    ASSERT_FALSE(seen[s]) << s;
    seen[s] = true;
    s = impasto_next_seq(s);
  }
  EXPECT_EQ(s, 1);
}

TEST(Seq, DiffIsTheSignedDistanceInTheCycle) {
  EXPECT_EQ(impasto_seq_diff(1, 65535), 1);  // 65535 -> 1 is one step
  EXPECT_EQ(impasto_seq_diff(65535, 1), -1);
  EXPECT_EQ(impasto_seq_diff(2, 65535), 2);
  EXPECT_EQ(impasto_seq_diff(10, 3), 7);
  EXPECT_EQ(impasto_seq_diff(3, 10), -7);
  EXPECT_EQ(impasto_seq_diff(0x1234, 0x1234), 0);
  // The half-way points: 32767 ahead and behind are the extremes.
  EXPECT_EQ(impasto_seq_diff(32768, 1), 32767);
  EXPECT_EQ(impasto_seq_diff(1, 32768), -32767);
  EXPECT_EQ(impasto_seq_diff(32769, 1), -32767);  // 32768 ahead is 32767 behind
  for (uint32_t a = 1; a <= 65535; a += 97) {
    for (uint32_t b = 1; b <= 65535; b += 89) {
      uint16_t ua = static_cast<uint16_t>(a);
      uint16_t ub = static_cast<uint16_t>(b);
      int32_t d = impasto_seq_diff(ua, ub);
      ASSERT_EQ(impasto_seq_diff(ua, ua), 0);
      ASSERT_LE(d, 32767);
      ASSERT_GE(d, -32767);
      ASSERT_EQ(impasto_seq_diff(ub, ua), -d) << a << " " << b;  // symmetry
      // Closed form: d == (a - b) mod 65535, taken in -32767..32767.
      int32_t m = ((static_cast<int32_t>(a) - static_cast<int32_t>(b)) % 65535 + 65535) % 65535;
      ASSERT_EQ(d, m > 32767 ? m - 65535 : m) << a << " " << b;
      // Stepping b forward by one brings a one closer (away from the half-way point).
      if (d > 0) {
        ASSERT_EQ(impasto_seq_diff(ua, impasto_next_seq(ub)), d - 1);
      }
    }
  }
}

}  // namespace
