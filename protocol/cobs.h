/* Consistent Overhead Byte Stuffing (S. Cheshire, M. Baker, "Consistent Overhead Byte
 * Stuffing", IEEE/ACM Trans. Networking 7(2), 1999).  Encoded data never contains 0x00, so
 * 0x00 delimits frames and a receiver resynchronises at the next delimiter after any error. */
#ifndef IMPASTO_PROTOCOL_COBS_H_
#define IMPASTO_PROTOCOL_COBS_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Worst-case encoded size of `n` input bytes (one code byte per 254 data bytes, plus one). */
#define IMPASTO_COBS_MAX_ENCODED(n) ((n) + (n) / 254u + 1u)

/* Encodes `len` bytes into `out` (no delimiter appended).  Returns the encoded length, or 0
 * when `cap` is too small. */
size_t impasto_cobs_encode(const uint8_t* in, size_t len, uint8_t* out, size_t cap);

/* Decodes `len` bytes (no delimiter) into `out`.  Returns the decoded length, or -1 when the
 * input is not valid COBS (a zero byte, a code running past the end) or `cap` is too small. */
long impasto_cobs_decode(const uint8_t* in, size_t len, uint8_t* out, size_t cap);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_PROTOCOL_COBS_H_ */
