/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0).
 * Parameters from the "Catalogue of parametrised CRC algorithms" (R. Williams / G. Cook,
 * reveng.sourceforge.io/crc-catalogue, entry CRC-16/IBM-3740, a.k.a. CCITT-FALSE):
 * check value over ASCII "123456789" is 0x29B1. */
#ifndef IMPASTO_PROTOCOL_CRC16_H_
#define IMPASTO_PROTOCOL_CRC16_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define IMPASTO_CRC16_INIT 0xFFFFu

/* Continues a CRC over `len` bytes; start with IMPASTO_CRC16_INIT. */
uint16_t impasto_crc16_update(uint16_t crc, const uint8_t* data, size_t len);
uint16_t impasto_crc16(const uint8_t* data, size_t len);

/* FNV-1a 32-bit (Fowler/Noll/Vo, offset basis 2166136261, prime 16777619), used for the
 * schema hash: cheap, deterministic, and the same on every compiler. */
uint32_t impasto_fnv1a32(const char* text);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_PROTOCOL_CRC16_H_ */
