/* Message structs, ids, codecs and constants, all expanded from messages.def. */
#ifndef IMPASTO_PROTOCOL_MESSAGES_H_
#define IMPASTO_PROTOCOL_MESSAGES_H_

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "protocol/messages.def"

#ifdef __cplusplus
extern "C" {
#endif

/* 2: 16-bit sequence numbers executed strictly in order, session nonce in IDENTIFY, dose
 * budget and X-sync edge fields (protocol/README.md). */
#define IMPASTO_PROTOCOL_VERSION 2u
#define IMPASTO_LAMP_COUNT 9u
#define IMPASTO_MAX_STEPS 32u
#define IMPASTO_TICK_HZ 1000000u      /* MCU ticks are microseconds on every board */
/* Limits on a sequence step, part of the contract so the host can refuse a bad file before
 * sending it; the firmware enforces them again (NAK BAD_DURATION). */
#define IMPASTO_MAX_SETTLE_MS 10000u
#define IMPASTO_MAX_TRIGGER_PULSE_US 1000000u
#define IMPASTO_MAX_EXPOSURE_TIMEOUT_MS 30000u
/* Longest any lamp may stay on without a break; DOSE reports each lamp's actual limit. */
#define IMPASTO_MAX_ON_MS 20000u
/* SET_DOSE_LIMIT.lamp_index for "every lamp". */
#define IMPASTO_ALL_LAMPS 0xFFu
#define IMPASTO_CLEAR_MAGIC 0xC1EA5AFEu /* CLEAR_SHUTDOWN must carry this: no stray clear */

/* STEP_DONE.flags */
#define IMPASTO_STEP_XSYNC_TIMEOUT 0x01u   /* X-sync never closed before exposure_timeout_ms */
#define IMPASTO_STEP_CURRENT_LOW 0x02u     /* a lamp was on but drew (almost) no current */
#define IMPASTO_STEP_XSYNC_STUCK 0x04u     /* X-sync already closed when the trigger rose */
#define IMPASTO_STEP_XSYNC_NO_RELEASE 0x08u /* closed but never released before the timeout */
#define IMPASTO_STEP_LAMP_DELAYED 0x10u    /* lamp-on waited for a lamp's minimum off-time */
/* Every flag that means "this frame's exposure is not known to be good". */
#define IMPASTO_STEP_XSYNC_FAULTS \
  (IMPASTO_STEP_XSYNC_TIMEOUT | IMPASTO_STEP_XSYNC_STUCK | IMPASTO_STEP_XSYNC_NO_RELEASE)

/* DOSE.flags */
#define IMPASTO_DOSE_RESTORED 0x01u /* counters came back from backup RAM after a reset */

/* STATUS.inputs */
#define IMPASTO_INPUT_DOOR_OPEN 0x01u
#define IMPASTO_INPUT_XSYNC 0x02u
#define IMPASTO_INPUT_TRIGGER 0x04u /* historical: the trigger output, also in outputs */

/* STATUS.outputs: what the controller drives, beside lamp_mask. */
#define IMPASTO_OUTPUT_TRIGGER 0x01u
#define IMPASTO_OUTPUT_LAMP_POWER 0x02u /* the master lamp-power pulse train is running */

typedef enum {
  IMPASTO_STATE_IDLE = 0,
  IMPASTO_STATE_SETTLING = 1,   /* lamp on, waiting settle_ms */
  IMPASTO_STATE_TRIGGERING = 2, /* trigger output high for trigger_pulse_us */
  IMPASTO_STATE_EXPOSING = 3,   /* waiting for X-sync or exposure_timeout_ms */
  IMPASTO_STATE_SHUTDOWN = 4,   /* latched: all outputs off until CLEAR_SHUTDOWN */
  IMPASTO_STATE_MANUAL = 5,     /* lamps switched by SET_LAMP, no sequence */
} impasto_state;

typedef enum {
  IMPASTO_SHUTDOWN_NONE = 0,
  IMPASTO_SHUTDOWN_HEARTBEAT_LOST = 1,
  IMPASTO_SHUTDOWN_DOOR_OPEN = 2,
  IMPASTO_SHUTDOWN_MAX_ON_TIME = 3, /* detail: the lamp index */
  IMPASTO_SHUTDOWN_WATCHDOG_RESET = 4,
  IMPASTO_SHUTDOWN_INTERNAL = 5,
  IMPASTO_SHUTDOWN_LAMP_STUCK_ON = 6,  /* current while every lamp is commanded off; detail: 100 mA */
  IMPASTO_SHUTDOWN_OVERCURRENT = 7,    /* more current than the lit lamps can draw; detail: 100 mA */
  IMPASTO_SHUTDOWN_DOSE_BUDGET = 8,    /* a lamp's rolling on-time budget spent; detail: lamp */
  IMPASTO_SHUTDOWN_BROWNOUT_RESET = 9, /* supply dropped below the BOR level */
  IMPASTO_SHUTDOWN_UNKNOWN_RESET = 10, /* no reset flag readable: cause unknown */
} impasto_shutdown_reason;

typedef enum {
  IMPASTO_NAK_BAD_FRAME = 1,     /* unused on the wire: bad frames are unanswerable */
  IMPASTO_NAK_UNKNOWN_ID = 2,
  IMPASTO_NAK_BAD_LENGTH = 3,
  IMPASTO_NAK_BAD_LAMP = 4,      /* detail: the index */
  IMPASTO_NAK_BAD_DURATION = 5,  /* detail: the field number */
  IMPASTO_NAK_BAD_STEP = 6,
  IMPASTO_NAK_BUSY = 7,          /* a sequence is running */
  IMPASTO_NAK_SHUT_DOWN = 8,     /* latched: only CLEAR_SHUTDOWN is accepted */
  IMPASTO_NAK_NOT_ARMED = 9,     /* no heartbeat yet: lamps may not switch on */
  IMPASTO_NAK_BAD_MAGIC = 10,
  IMPASTO_NAK_SCHEMA_MISMATCH = 11, /* no matching IDENTIFY in this session yet */
  IMPASTO_NAK_DOOR_OPEN = 12,
  IMPASTO_NAK_NOT_SHUT_DOWN = 13,
  IMPASTO_NAK_STALE = 14,         /* seq behind the session and not executed: superseded */
  IMPASTO_NAK_ABOVE_CEILING = 15, /* a limit above the compiled ceiling; detail: field */
  IMPASTO_NAK_LAMP_RESTING = 16,  /* its minimum off-time has not passed; detail: lamp */
  IMPASTO_NAK_DOSE_BUDGET = 17,   /* would exceed a lamp's rolling budget; detail: lamp */
} impasto_nak_reason;

typedef enum {
  IMPASTO_RESET_UNKNOWN = 0, /* no flag set (the emulator's RCC reads 0) */
  IMPASTO_RESET_POWER_ON = 1,
  IMPASTO_RESET_PIN = 2,
  IMPASTO_RESET_SOFTWARE = 3,
  IMPASTO_RESET_WATCHDOG = 4,
  IMPASTO_RESET_BROWNOUT = 5,
  IMPASTO_RESET_LOW_POWER = 6,
} impasto_reset_cause;

typedef enum { IMPASTO_BOARD_STM32F405 = 1, IMPASTO_BOARD_POSIX = 2 } impasto_board;

/* Ids. */
#define IMPASTO_ENUM_ID(NAME, name, id, dir, FIELDS) IMPASTO_MSG_##NAME = id,
typedef enum { IMPASTO_MESSAGES(IMPASTO_ENUM_ID) } impasto_msg_id;
#undef IMPASTO_ENUM_ID

/* Structs.  `impasto_end_` keeps field-less messages legal C; it is never on the wire. */
typedef uint8_t impasto_u8_t;
typedef uint16_t impasto_u16_t;
typedef uint32_t impasto_u32_t;
#define IMPASTO_DECL_FIELD(type, fname, unit) impasto_##type##_t fname;
#define IMPASTO_DECL_STRUCT(NAME, name, id, dir, FIELDS) \
  typedef struct {                                       \
    FIELDS(IMPASTO_DECL_FIELD)                           \
    uint8_t impasto_end_;                                \
  } impasto_msg_##name;
IMPASTO_MESSAGES(IMPASTO_DECL_STRUCT)
#undef IMPASTO_DECL_STRUCT
#undef IMPASTO_DECL_FIELD

/* Fixed payload sizes (every field is fixed width). */
#define IMPASTO_SIZE_u8 1
#define IMPASTO_SIZE_u16 2
#define IMPASTO_SIZE_u32 4
#define IMPASTO_SIZE_FIELD(type, fname, unit) +IMPASTO_SIZE_##type
#define IMPASTO_SIZE_ENUM(NAME, name, id, dir, FIELDS) \
  IMPASTO_PAYLOAD_SIZE_##NAME = 0 FIELDS(IMPASTO_SIZE_FIELD),
enum { IMPASTO_MESSAGES(IMPASTO_SIZE_ENUM) IMPASTO_PAYLOAD_SIZE_END_ };
#undef IMPASTO_SIZE_ENUM

/* Codecs: encode returns the payload length (0 only if `cap` is too small, or for field-less
 * messages); decode accepts exactly the schema's payload length and nothing else. */
#define IMPASTO_DECL_CODEC(NAME, name, id, dir, FIELDS)                                  \
  size_t impasto_encode_##name(const impasto_msg_##name* m, uint8_t* out, size_t cap);  \
  bool impasto_decode_##name(const uint8_t* in, size_t len, impasto_msg_##name* m);
IMPASTO_MESSAGES(IMPASTO_DECL_CODEC)
#undef IMPASTO_DECL_CODEC

/* "NAME" for a known id, NULL for an unknown one.  Its switch is also the compile-time check
 * that no two messages share an id (duplicate case labels do not compile). */
const char* impasto_msg_name(uint8_t id);
/* Payload size for a known id, -1 for an unknown one. */
int impasto_msg_payload_size(uint8_t id);
/* The schema as text (every message, id, field, type and unit) and its FNV-1a hash. */
const char* impasto_schema_text(void);
uint32_t impasto_schema_hash(void);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_PROTOCOL_MESSAGES_H_ */
