/* The portable firmware core: link (framing, replies, duplicate suppression), safety (the
 * one shutdown path, heartbeat, door, on-time, light dose) and the sequencer.  A board calls
 * fw_core_init once, fw_core_rx with received bytes and fw_core_poll as often as it can. */
#ifndef IMPASTO_FIRMWARE_CORE_H_
#define IMPASTO_FIRMWARE_CORE_H_

#include <stdbool.h>
#include <stdint.h>

#include "firmware/core/sequencer.h"
#include "protocol/frame.h"
#include "protocol/messages.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FW_FIRMWARE_VERSION 1u
/* The host sends a heartbeat every 250 ms; four missed (1 s of silence) is a lost host. */
#define FW_HEARTBEAT_PERIOD_MS 250u
#define FW_HEARTBEAT_MISSES 4u
#define FW_REPLY_CACHE 8u /* > the host's window (4), so a retransmit always finds its reply */

typedef struct {
  uint8_t seq;
  uint8_t cmd_id; /* the command it answered: a retransmit repeats seq *and* id */
  uint8_t len;
  uint8_t bytes[IMPASTO_MAX_ENCODED];
} fw_cached_reply;

typedef struct {
  fw_sequencer seq;
  impasto_deframer deframer;
  uint8_t board;
  uint8_t reset_cause;
  /* Link. */
  bool host_ok; /* an IDENTIFY with our protocol version and schema hash arrived */
  uint16_t event_seq;
  fw_cached_reply cache[FW_REPLY_CACHE];
  uint8_t cache_next;
  uint8_t current_cmd_id;
  uint32_t tx_dropped;
  /* Safety. */
  bool shutdown;
  uint8_t shutdown_reason;
  uint8_t shutdown_detail;
  bool armed; /* heartbeats are arriving; required before any lamp goes on */
  uint32_t last_heartbeat_ticks;
  bool door_open;
  bool xsync;
  /* Outputs. */
  uint16_t manual_mask;
  uint16_t lamp_mask;
  bool trigger;
  /* Dose: total on-time per lamp, and when each lit lamp last went on. */
  uint32_t on_since_ticks[IMPASTO_LAMP_COUNT];
  uint32_t dose_ms[IMPASTO_LAMP_COUNT];
  uint32_t dose_rem_us[IMPASTO_LAMP_COUNT];
  uint32_t last_poll_ticks;
} fw_core;

/* Emits STARTING; a watchdog reset latches IMPASTO_SHUTDOWN_WATCHDOG_RESET at once. */
void fw_core_init(fw_core* c, uint8_t board, uint8_t reset_cause, uint32_t now);
void fw_core_rx(fw_core* c, const uint8_t* data, uint32_t len, uint32_t now);
void fw_core_poll(fw_core* c, uint32_t now);
/* The one safe-shutdown path: outputs off now, sequence aborted, reason latched (the first
 * reason wins), SHUTDOWN event sent.  Only CLEAR_SHUTDOWN lifts it. */
void fw_core_shutdown(fw_core* c, uint8_t reason, uint8_t detail, uint32_t now);
impasto_state fw_core_state(const fw_core* c);

/* link.c */
void fw_link_handle(fw_core* c, const impasto_frame* f, uint32_t now);
void fw_link_send(fw_core* c, uint8_t seq, uint8_t msg_id, const uint8_t* payload,
                  uint32_t len);
uint16_t fw_link_next_event_seq(fw_core* c);
/* core.c, used by link.c */
void fw_core_drive(fw_core* c, uint32_t now);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_FIRMWARE_CORE_H_ */
