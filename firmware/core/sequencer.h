/* The capture sequencer as an explicit state machine: a pure step function of
 * (state, inputs, now) with no I/O, so every transition is tested on the host.
 *
 * Per step: (wait until each of the step's lamps has rested its minimum off-time) -> lamps on
 * -> settle_ms -> trigger high for trigger_pulse_us -> X-sync closes (the shutter is open)
 * -> X-sync releases (the shutter has closed) -> FW_XSYNC_RELEASE_MARGIN_US -> lamps off ->
 * a STEP_DONE event.  exposure_timeout_ms, counted from the trigger edge, bounds the wait:
 * a contact that never closes, was already closed at the trigger (stuck) or never releases
 * ends the step at the timeout with a flag.  X-sync comes as board-timestamped edges, so
 * the times are exact whatever the poll rate, and a level held closed confirms nothing. */
#ifndef IMPASTO_FIRMWARE_SEQUENCER_H_
#define IMPASTO_FIRMWARE_SEQUENCER_H_

#include <stdbool.h>
#include <stdint.h>

#include "protocol/messages.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
  uint16_t lamp_mask;
  uint16_t settle_ms;
  uint32_t trigger_pulse_us;
  uint16_t exposure_timeout_ms;
} fw_step;

/* Lamp stays on this long after the X-sync contact releases: the second shutter curtain's
 * travel (a few ms on a focal-plane shutter) and the release contact's bounce. */
#define FW_XSYNC_RELEASE_MARGIN_US 5000u
#define FW_SEQ_MAX_EDGES 8u

typedef struct {
  impasto_state state; /* IDLE, SETTLING, TRIGGERING or EXPOSING */
  fw_step steps[IMPASTO_MAX_STEPS];
  uint32_t loaded; /* bit i: steps[i] was loaded */
  uint8_t step_count;
  uint8_t step_index;
  uint32_t lamp_on_ticks;
  uint32_t trigger_ticks;
  uint32_t xsync_ticks;
  uint32_t release_ticks;
  bool xsync_seen;
  bool released;
  bool stuck;         /* the contact was closed when the trigger rose */
  bool begin_pending; /* the step's lamps go on once they may (lamps_ready) */
  bool delayed;       /* the step waited for a lamp's minimum off-time */
  uint16_t current_ma;
} fw_sequencer;

typedef struct {
  bool xsync; /* the contact's level now */
  uint8_t edge_count;
  struct {
    uint32_t ticks;
    bool closed;
  } edges[FW_SEQ_MAX_EDGES]; /* X-sync edges since the last call, oldest first */
  uint16_t lamp_current_ma;
  /* The pending step's lamps may light now (minimum off-time rested, budget left); the core
   * computes it for fw_seq_pending_mask(). */
  bool lamps_ready;
} fw_seq_inputs;

typedef struct {
  uint16_t lamp_mask;
  bool trigger;
  bool step_done; /* `event` is valid */
  bool sequence_done;
  impasto_msg_step_done event; /* event_seq left 0: the link numbers events */
} fw_seq_outputs;

void fw_seq_init(fw_sequencer* s);
/* Validates and stores a step; returns 0 or an impasto_nak_reason, with *detail naming the
 * offending lamp or field (1 settle_ms, 2 trigger_pulse_us, 3 exposure_timeout_ms, 4 total). */
uint8_t fw_seq_load(fw_sequencer* s, const impasto_msg_load_step* m, uint8_t* detail);
/* Starts steps 0..count-1; returns 0 or an impasto_nak_reason. */
uint8_t fw_seq_start(fw_sequencer* s, uint8_t count, uint32_t now);
/* Advances the machine; `out` gets the outputs to drive.  Safe to call at any rate. */
void fw_seq_step(fw_sequencer* s, const fw_seq_inputs* in, uint32_t now, fw_seq_outputs* out);
/* Ends any running sequence; outputs go off on the next fw_seq_step. */
void fw_seq_abort(fw_sequencer* s);
bool fw_seq_running(const fw_sequencer* s);
/* The lamps of the step waiting to light, 0 when none is waiting. */
uint16_t fw_seq_pending_mask(const fw_sequencer* s);

/* Longest a lamp may stay on without a break (its dose limit per switch-on), per lamp. */
uint32_t fw_max_on_ms(uint8_t lamp);

/* Limits on step fields: beyond them a request is absurd for a capture booth. */
#define FW_MAX_SETTLE_MS IMPASTO_MAX_SETTLE_MS
#define FW_MAX_TRIGGER_PULSE_US IMPASTO_MAX_TRIGGER_PULSE_US
#define FW_MAX_EXPOSURE_TIMEOUT_MS IMPASTO_MAX_EXPOSURE_TIMEOUT_MS

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_FIRMWARE_SEQUENCER_H_ */
