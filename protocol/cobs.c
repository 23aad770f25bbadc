#include "protocol/cobs.h"

size_t impasto_cobs_encode(const uint8_t* in, size_t len, uint8_t* out, size_t cap) {
  if (cap < IMPASTO_COBS_MAX_ENCODED(len)) return 0;
  size_t code_pos = 0;  /* where the current block's code byte goes */
  size_t o = 1;
  uint8_t code = 1;     /* 1 + number of non-zero bytes in the current block */
  for (size_t i = 0; i < len; ++i) {
    if (in[i] == 0) {
      out[code_pos] = code;
      code_pos = o++;
      code = 1;
      continue;
    }
    out[o++] = in[i];
    if (++code == 0xFF && i + 1 < len) {
      /* A full block of 254 non-zero bytes ends without an implied zero; a new block
       * starts only if input remains (the canonical form: no empty trailing block). */
      out[code_pos] = code;
      code_pos = o++;
      code = 1;
    }
  }
  out[code_pos] = code;
  return o;
}

long impasto_cobs_decode(const uint8_t* in, size_t len, uint8_t* out, size_t cap) {
  size_t i = 0;
  size_t o = 0;
  while (i < len) {
    uint8_t code = in[i++];
    if (code == 0) return -1;
    for (uint8_t k = 1; k < code; ++k) {
      if (i >= len || in[i] == 0 || o >= cap) return -1;
      out[o++] = in[i++];
    }
    /* Every block but a full one (0xFF) or the last one stands for a trailing zero. */
    if (code != 0xFF && i < len) {
      if (o >= cap) return -1;
      out[o++] = 0;
    }
  }
  return (long)o;
}
