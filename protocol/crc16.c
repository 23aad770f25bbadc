/* Bitwise CRC-16/CCITT-FALSE: 8 shifts per byte; a table would cost 512 bytes of flash for
 * a link that carries a few hundred bytes a second. */
#include "protocol/crc16.h"

uint16_t impasto_crc16_update(uint16_t crc, const uint8_t* data, size_t len) {
  for (size_t i = 0; i < len; ++i) {
    crc ^= (uint16_t)((uint16_t)data[i] << 8);
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
  }
  return crc;
}

uint16_t impasto_crc16(const uint8_t* data, size_t len) {
  return impasto_crc16_update(IMPASTO_CRC16_INIT, data, len);
}

uint32_t impasto_fnv1a32(const char* text) {
  uint32_t hash = 2166136261u;
  for (const char* c = text; *c != '\0'; ++c) {
    hash ^= (uint8_t)*c;
    hash *= 16777619u;
  }
  return hash;
}
