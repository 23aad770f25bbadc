/* Codecs expanded from messages.def.  Little-endian, fixed width, exact lengths. */
#include "protocol/messages.h"

#include "protocol/crc16.h"

/* A function, not an inline `<`: for field-less messages the bound is 0 and a bare
 * comparison would trip -Wtype-limits. */
static bool Fits(size_t cap, size_t need) { return cap >= need; }

static void put_u8(uint8_t** p, uint8_t v) { *(*p)++ = v; }
static void put_u16(uint8_t** p, uint16_t v) {
  put_u8(p, (uint8_t)(v & 0xFFu));
  put_u8(p, (uint8_t)(v >> 8));
}
static void put_u32(uint8_t** p, uint32_t v) {
  put_u16(p, (uint16_t)(v & 0xFFFFu));
  put_u16(p, (uint16_t)(v >> 16));
}
static uint8_t get_u8(const uint8_t** p) { return *(*p)++; }
static uint16_t get_u16(const uint8_t** p) {
  uint16_t lo = get_u8(p);
  return (uint16_t)(lo | (uint16_t)(get_u8(p) << 8));
}
static uint32_t get_u32(const uint8_t** p) {
  uint32_t lo = get_u16(p);
  return lo | ((uint32_t)get_u16(p) << 16);
}

#define IMPASTO_PUT_FIELD(type, fname, unit) put_##type(&p, m->fname);
#define IMPASTO_GET_FIELD(type, fname, unit) m->fname = get_##type(&p);
#define IMPASTO_DEFINE_CODEC(NAME, name, id, dir, FIELDS)                               \
  size_t impasto_encode_##name(const impasto_msg_##name* m, uint8_t* out, size_t cap) { \
    if (!Fits(cap, (size_t)IMPASTO_PAYLOAD_SIZE_##NAME)) return 0;                      \
    uint8_t* p = out;                                                                   \
    (void)m;                                                                            \
    FIELDS(IMPASTO_PUT_FIELD)                                                           \
    return (size_t)(p - out);                                                           \
  }                                                                                     \
  bool impasto_decode_##name(const uint8_t* in, size_t len, impasto_msg_##name* m) {    \
    if (len != (size_t)IMPASTO_PAYLOAD_SIZE_##NAME) return false;                       \
    const uint8_t* p = in;                                                              \
    m->impasto_end_ = 0;                                                                \
    FIELDS(IMPASTO_GET_FIELD)                                                           \
    (void)p;                                                                            \
    return true;                                                                        \
  }
IMPASTO_MESSAGES(IMPASTO_DEFINE_CODEC)
#undef IMPASTO_DEFINE_CODEC

const char* impasto_msg_name(uint8_t id) {
  switch (id) {
#define IMPASTO_NAME_CASE(NAME, name, mid, dir, FIELDS) \
  case mid:                                             \
    return #NAME;
    IMPASTO_MESSAGES(IMPASTO_NAME_CASE)
#undef IMPASTO_NAME_CASE
    default:
      return NULL;
  }
}

int impasto_msg_payload_size(uint8_t id) {
  switch (id) {
#define IMPASTO_SIZE_CASE(NAME, name, mid, dir, FIELDS) \
  case mid:                                             \
    return IMPASTO_PAYLOAD_SIZE_##NAME;
    IMPASTO_MESSAGES(IMPASTO_SIZE_CASE)
#undef IMPASTO_SIZE_CASE
    default:
      return -1;
  }
}

/* One line per message: "NAME id dir: type name unit; ..." — built by the preprocessor, so
 * the text, and therefore the hash, changes whenever the schema does. */
#define IMPASTO_TEXT_FIELD(type, fname, unit) " " #type " " #fname " " #unit ";"
#define IMPASTO_TEXT_MSG(NAME, name, id, dir, FIELDS) \
  #NAME " " #id " " #dir ":" FIELDS(IMPASTO_TEXT_FIELD) "\n"
static const char kSchemaText[] = "impasto-lamp-protocol\n" IMPASTO_MESSAGES(IMPASTO_TEXT_MSG);

const char* impasto_schema_text(void) { return kSchemaText; }

/* Recomputed on each call (about 2 kB of text): no mutable static shared between threads. */
uint32_t impasto_schema_hash(void) { return impasto_fnv1a32(kSchemaText); }
