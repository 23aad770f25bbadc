/* Framing: [seq u16 LE][msg_id u8][payload 0..64][crc16 u16 LE], COBS-encoded, then 0x00.
 *
 * Why COBS and a delimiter rather than Klipper's length+sync byte: after any corruption the
 * receiver resynchronises at the very next 0x00, and a zero can never appear inside a frame,
 * so a lost byte costs exactly one frame.  The CRC (crc16.h) covers seq, id and payload.
 * Frames longer than IMPASTO_MAX_ENCODED before a delimiter are discarded whole. */
#ifndef IMPASTO_PROTOCOL_FRAME_H_
#define IMPASTO_PROTOCOL_FRAME_H_

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "protocol/cobs.h"

#ifdef __cplusplus
extern "C" {
#endif

#define IMPASTO_MAX_PAYLOAD 64u
#define IMPASTO_FRAME_OVERHEAD 5u /* seq u16, id, crc16 */
#define IMPASTO_MAX_RAW (IMPASTO_MAX_PAYLOAD + IMPASTO_FRAME_OVERHEAD)
/* COBS-encoded raw frame plus the 0x00 delimiter. */
#define IMPASTO_MAX_ENCODED (IMPASTO_COBS_MAX_ENCODED(IMPASTO_MAX_RAW) + 1u)

typedef struct {
  uint16_t seq; /* 0 for events; commands and their replies 1..65535 */
  uint8_t msg_id;
  uint8_t payload_len;
  uint8_t payload[IMPASTO_MAX_PAYLOAD];
} impasto_frame;

/* Encodes a frame including the trailing 0x00.  Returns its length, 0 if `payload_len` is
 * over IMPASTO_MAX_PAYLOAD or `cap` is too small. */
size_t impasto_frame_encode(uint16_t seq, uint8_t msg_id, const uint8_t* payload,
                            size_t payload_len, uint8_t* out, size_t cap);

typedef enum {
  IMPASTO_DEFRAME_PENDING = 0, /* byte consumed, no frame finished */
  IMPASTO_DEFRAME_OK = 1,      /* *out holds a frame with a good CRC */
  IMPASTO_DEFRAME_EMPTY = 2,   /* a lone delimiter (idle line, or sender resync) */
  IMPASTO_DEFRAME_TOO_LONG = 3,
  IMPASTO_DEFRAME_BAD_COBS = 4,
  IMPASTO_DEFRAME_TOO_SHORT = 5,
  IMPASTO_DEFRAME_BAD_CRC = 6,
} impasto_deframe_result;

typedef struct {
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t len;
  bool overflow; /* dropping bytes until the next delimiter */
  uint32_t good_frames;
  uint32_t bad_frames; /* every result >= IMPASTO_DEFRAME_TOO_LONG */
} impasto_deframer;

void impasto_deframer_init(impasto_deframer* d);
/* Feeds one received byte. */
impasto_deframe_result impasto_deframer_push(impasto_deframer* d, uint8_t byte,
                                             impasto_frame* out);
const char* impasto_deframe_result_name(impasto_deframe_result r);

/* Sequence numbers for commands run 1..65535 and skip 0 (0 marks events). */
static inline uint16_t impasto_next_seq(uint16_t seq) {
  return seq == 65535u ? 1u : (uint16_t)(seq + 1u);
}

/* How far `a` is ahead of `b` (negative: behind) in the 65535-long cycle of command
 * sequence numbers, in -32767..32767.  Both must be nonzero. */
static inline int32_t impasto_seq_diff(uint16_t a, uint16_t b) {
  int32_t d = ((int32_t)a - (int32_t)b) % 65535;
  if (d > 32767) d -= 65535;
  if (d < -32767) d += 65535;
  return d;
}

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_PROTOCOL_FRAME_H_ */
