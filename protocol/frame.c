#include "protocol/frame.h"

#include <string.h>

#include "protocol/crc16.h"

size_t impasto_frame_encode(uint16_t seq, uint8_t msg_id, const uint8_t* payload,
                            size_t payload_len, uint8_t* out, size_t cap) {
  if (payload_len > IMPASTO_MAX_PAYLOAD) return 0;
  uint8_t raw[IMPASTO_MAX_RAW];
  raw[0] = (uint8_t)(seq & 0xFFu);
  raw[1] = (uint8_t)(seq >> 8);
  raw[2] = msg_id;
  if (payload_len > 0) memcpy(raw + 3, payload, payload_len);
  uint16_t crc = impasto_crc16(raw, payload_len + 3);
  raw[payload_len + 3] = (uint8_t)(crc & 0xFFu);
  raw[payload_len + 4] = (uint8_t)(crc >> 8);
  if (cap < 1) return 0;
  size_t n = impasto_cobs_encode(raw, payload_len + IMPASTO_FRAME_OVERHEAD, out, cap - 1);
  if (n == 0) return 0;
  out[n] = 0x00;
  return n + 1;
}

void impasto_deframer_init(impasto_deframer* d) { memset(d, 0, sizeof(*d)); }

static impasto_deframe_result Finish(impasto_deframer* d, impasto_frame* out) {
  uint8_t raw[IMPASTO_MAX_RAW];
  long n = impasto_cobs_decode(d->buf, d->len, raw, sizeof(raw));
  d->len = 0;
  if (n < 0) return IMPASTO_DEFRAME_BAD_COBS;
  if (n < (long)IMPASTO_FRAME_OVERHEAD) return IMPASTO_DEFRAME_TOO_SHORT;
  size_t body = (size_t)n - 2;
  uint16_t want = (uint16_t)(raw[body] | (uint16_t)(raw[body + 1] << 8));
  if (impasto_crc16(raw, body) != want) return IMPASTO_DEFRAME_BAD_CRC;
  out->seq = (uint16_t)(raw[0] | (uint16_t)(raw[1] << 8));
  out->msg_id = raw[2];
  out->payload_len = (uint8_t)(body - 3);
  if (out->payload_len > 0) memcpy(out->payload, raw + 3, out->payload_len);
  return IMPASTO_DEFRAME_OK;
}

impasto_deframe_result impasto_deframer_push(impasto_deframer* d, uint8_t byte,
                                             impasto_frame* out) {
  impasto_deframe_result r = IMPASTO_DEFRAME_PENDING;
  if (byte == 0x00) {
    if (d->overflow) {
      r = IMPASTO_DEFRAME_TOO_LONG;
    } else if (d->len == 0) {
      return IMPASTO_DEFRAME_EMPTY;
    } else {
      r = Finish(d, out);
    }
    d->overflow = false;
    d->len = 0;
  } else if (d->overflow) {
    return IMPASTO_DEFRAME_PENDING;
  } else if (d->len >= IMPASTO_MAX_ENCODED - 1u) {
    d->overflow = true;
    d->len = 0;
    return IMPASTO_DEFRAME_PENDING;
  } else {
    d->buf[d->len++] = byte;
    return IMPASTO_DEFRAME_PENDING;
  }
  if (r == IMPASTO_DEFRAME_OK) {
    d->good_frames++;
  } else {
    d->bad_frames++;
  }
  return r;
}

const char* impasto_deframe_result_name(impasto_deframe_result r) {
  switch (r) {
    case IMPASTO_DEFRAME_PENDING: return "pending";
    case IMPASTO_DEFRAME_OK: return "ok";
    case IMPASTO_DEFRAME_EMPTY: return "empty";
    case IMPASTO_DEFRAME_TOO_LONG: return "frame too long";
    case IMPASTO_DEFRAME_BAD_COBS: return "invalid COBS";
    case IMPASTO_DEFRAME_TOO_SHORT: return "frame too short";
    case IMPASTO_DEFRAME_BAD_CRC: return "CRC mismatch";
  }
  return "unknown";
}
