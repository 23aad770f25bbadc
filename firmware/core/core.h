/* The portable firmware core: link (framing, in-order exactly-once commands), safety (the
 * one shutdown path, heartbeat, door, lamp current, on-time, dose budget, master lamp
 * power) and the sequencer.  A board calls fw_core_init once, fw_core_rx with received
 * bytes and fw_core_poll as often as it can. */
#ifndef IMPASTO_FIRMWARE_CORE_H_
#define IMPASTO_FIRMWARE_CORE_H_

#include <stdbool.h>
#include <stdint.h>

#include "firmware/core/dose.h"
#include "firmware/core/sequencer.h"
#include "protocol/frame.h"
#include "protocol/messages.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FW_FIRMWARE_VERSION 2u
/* The host sends a heartbeat every 250 ms; four missed (1 s of silence) is a lost host. */
#define FW_HEARTBEAT_PERIOD_MS 250u
#define FW_HEARTBEAT_MISSES 4u
/* Replies of the last 8 executed commands, indexed by seq: twice the host's window (4), so
 * every command the host can still be retransmitting finds its reply. */
#define FW_REPLY_CACHE 8u
/* An ABORT up to this far ahead of the expected seq runs at once (the commands it skips
 * were lost or are late, and are superseded); further ahead it is a frame from nowhere. */
#define FW_ABORT_MAX_JUMP 64

/* Lamp current monitor.  The ADC measures the summed supply current of all lamps.
 * Stuck lamp: more than FW_STUCK_MA while every lamp is commanded off, for longer than
 * FW_STUCK_DEBOUNCE_US (the switch-off transient of a MOSFET-switched filament is
 * microseconds; 20 ms also rides out a reading taken across the switch-off).  500 mA is 8 %
 * of one lamp and 31 ADC counts (16 mA per count), far above the sense amplifier's offset.
 * Over-current: more than the lit lamps' band, n * nominal * 5/4 + nominal/2, for longer
 * than FW_OVERCURRENT_DEBOUNCE_US; the band allows lamps 25 % over nominal and still
 * catches one extra (stuck) lamp when one or two are lit, as every sequence step lights
 * one; 60 ms rides out a cold halogen filament's inrush (several times its rating for a few
 * tens of ms). */
#define FW_LAMP_NOMINAL_MA 6250u /* 150 W at 24 V (METHOD.md: the paper's projectors) */
#define FW_STUCK_MA 500u
#define FW_STUCK_DEBOUNCE_US 20000u
#define FW_OVERCURRENT_DEBOUNCE_US 60000u

typedef struct {
  uint16_t seq; /* 0: empty */
  uint8_t cmd_id; /* the command it answered: a retransmit repeats seq *and* id */
  uint8_t len;
  uint8_t bytes[IMPASTO_MAX_ENCODED];
} fw_cached_reply;

typedef struct {
  fw_sequencer seq;
  fw_dose dose;
  impasto_deframer deframer;
  uint8_t board;
  uint8_t reset_cause;
  /* Link (protocol/README.md, "Link semantics"). */
  bool session;           /* an IDENTIFY with our protocol version and schema hash arrived */
  uint32_t session_nonce; /* the host's, from that IDENTIFY */
  uint16_t expected_seq;  /* the only command seq that may execute next */
  uint16_t epoch;         /* +1 at every new session and every ABORT */
  uint16_t event_seq;
  fw_cached_reply cache[FW_REPLY_CACHE]; /* slot seq % FW_REPLY_CACHE */
  uint8_t current_cmd_id;
  uint32_t tx_dropped;
  uint16_t rx_stale;        /* commands behind the session: re-answered or refused */
  uint16_t rx_out_of_order; /* commands ahead of a gap: dropped, the host re-sends */
  /* Safety. */
  bool shutdown;
  uint8_t shutdown_reason;
  uint8_t shutdown_detail;
  bool armed; /* heartbeats are arriving; required before any lamp goes on */
  uint32_t last_heartbeat_ticks;
  bool door_open;
  bool xsync;
  uint16_t current_ma;           /* last lamp-current reading */
  bool stuck_pending;            /* current while dark, since stuck_since_ticks */
  uint32_t stuck_since_ticks;
  bool over_pending;             /* current above the band, since over_since_ticks */
  uint32_t over_since_ticks;
  uint16_t xsync_faults;         /* steps flagged stuck, missed or unreleased */
  /* Outputs. */
  uint16_t manual_mask;
  uint16_t lamp_mask;
  bool trigger;
  bool lamp_power;
  uint32_t last_poll_ticks;
} fw_core;

/* Emits STARTING.  A watchdog, brown-out or unknown reset latches shutdown at once (the
 * outputs were in an unknown state, or the supply is suspect: a person must look). */
void fw_core_init(fw_core* c, uint8_t board, uint8_t reset_cause, uint32_t now);
void fw_core_rx(fw_core* c, const uint8_t* data, uint32_t len, uint32_t now);
void fw_core_poll(fw_core* c, uint32_t now);
/* The one safe-shutdown path: outputs off now, lamp power dropped, sequence aborted,
 * reason latched (the first reason wins), SHUTDOWN event sent.  Only CLEAR_SHUTDOWN lifts
 * it. */
void fw_core_shutdown(fw_core* c, uint8_t reason, uint8_t detail, uint32_t now);
impasto_state fw_core_state(const fw_core* c);
/* Whether the master lamp power is enabled (the board pulses its pin on every poll then). */
bool fw_core_lamp_power(const fw_core* c);

/* link.c */
void fw_link_handle(fw_core* c, const impasto_frame* f, uint32_t now);
void fw_link_send(fw_core* c, uint16_t seq, uint8_t msg_id, const uint8_t* payload,
                  uint32_t len);
uint16_t fw_link_next_event_seq(fw_core* c);
/* core.c, used by link.c */
void fw_core_drive(fw_core* c, uint32_t now);
/* A new owner (new session) or an ABORT: sequence stopped, manual lamps off. */
void fw_core_go_dark(fw_core* c, uint32_t now);
/* 0 when `mask` may light now, else an impasto_nak_reason with *detail the lamp. */
uint8_t fw_core_may_light(const fw_core* c, uint16_t mask, uint32_t now, uint8_t* detail);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_FIRMWARE_CORE_H_ */
