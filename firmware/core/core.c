#include "firmware/core/core.h"

#include <string.h>

#include "firmware/core/board.h"

void fw_core_init(fw_core* c, uint8_t board, uint8_t reset_cause, uint32_t now) {
  memset(c, 0, sizeof(*c));
  fw_seq_init(&c->seq);
  impasto_deframer_init(&c->deframer);
  c->board = board;
  c->reset_cause = reset_cause;
  c->last_poll_ticks = now;
  board_set_lamps(0);
  board_set_trigger(false);
  impasto_msg_starting m = {.event_seq = fw_link_next_event_seq(c), .reset_cause = reset_cause};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, 0, IMPASTO_MSG_STARTING, p, (uint32_t)impasto_encode_starting(&m, p, sizeof p));
  /* A watchdog reset means the main loop hung with outputs in an unknown state: the host
   * must look at the booth before anything lights again. */
  if (reset_cause == IMPASTO_RESET_WATCHDOG) {
    fw_core_shutdown(c, IMPASTO_SHUTDOWN_WATCHDOG_RESET, 0, now);
  }
}

impasto_state fw_core_state(const fw_core* c) {
  if (c->shutdown) return IMPASTO_STATE_SHUTDOWN;
  if (fw_seq_running(&c->seq)) return c->seq.state;
  if (c->manual_mask != 0) return IMPASTO_STATE_MANUAL;
  return IMPASTO_STATE_IDLE;
}

void fw_core_shutdown(fw_core* c, uint8_t reason, uint8_t detail, uint32_t now) {
  uint16_t before = c->lamp_mask;
  board_set_lamps(0);
  board_set_trigger(false);
  c->lamp_mask = 0;
  c->trigger = false;
  c->manual_mask = 0;
  c->armed = false;
  fw_seq_abort(&c->seq);
  if (c->shutdown) return; /* latched already: keep the first reason */
  c->shutdown = true;
  c->shutdown_reason = reason;
  c->shutdown_detail = detail;
  impasto_msg_shutdown m = {.event_seq = fw_link_next_event_seq(c), .reason = reason,
                            .detail = detail, .mcu_ticks = now, .lamp_mask_before = before};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, 0, IMPASTO_MSG_SHUTDOWN, p, (uint32_t)impasto_encode_shutdown(&m, p, sizeof p));
}

void fw_core_rx(fw_core* c, const uint8_t* data, uint32_t len, uint32_t now) {
  impasto_frame f;
  for (uint32_t i = 0; i < len; ++i) {
    if (impasto_deframer_push(&c->deframer, data[i], &f) == IMPASTO_DEFRAME_OK) {
      fw_link_handle(c, &f, now);
    }
  }
}

/* Adds the time since the last poll to each lit lamp's dose (ms with a us remainder, so no
 * time is lost however often poll runs). */
static void AccumulateDose(fw_core* c, uint32_t now) {
  /* A time stamp older than the last accounting (a command stamped before a poll that ran
   * first) adds nothing rather than wrapping to ~71 minutes. */
  if ((int32_t)(now - c->last_poll_ticks) <= 0) return;
  uint32_t dt_us = now - c->last_poll_ticks;
  c->last_poll_ticks = now;
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    if ((c->lamp_mask & (1u << i)) == 0) continue;
    uint32_t total = c->dose_rem_us[i] + dt_us;
    c->dose_ms[i] += total / 1000u;
    c->dose_rem_us[i] = total % 1000u;
  }
}

static void CheckSafety(fw_core* c, uint32_t now) {
  if (c->shutdown) return;
  bool active = c->lamp_mask != 0 || fw_seq_running(&c->seq);
  if (c->door_open && active) {
    fw_core_shutdown(c, IMPASTO_SHUTDOWN_DOOR_OPEN, 0, now);
    return;
  }
  if (c->armed &&
      now - c->last_heartbeat_ticks > FW_HEARTBEAT_PERIOD_MS * FW_HEARTBEAT_MISSES * 1000u) {
    if (active) {
      fw_core_shutdown(c, IMPASTO_SHUTDOWN_HEARTBEAT_LOST, 0, now);
      return;
    }
    c->armed = false; /* nothing lit: the host left; it must heartbeat before lighting */
  }
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    if ((c->lamp_mask & (1u << i)) &&
        now - c->on_since_ticks[i] > fw_max_on_ms(i) * 1000u) {
      fw_core_shutdown(c, IMPASTO_SHUTDOWN_MAX_ON_TIME, i, now);
      return;
    }
  }
}

static void SetOutputs(fw_core* c, uint16_t mask, bool trigger, uint32_t now) {
  if (c->shutdown || c->door_open) {
    mask = 0;
    trigger = false;
  }
  /* Account the time up to now under the old mask before it changes: a lamp switched on and
   * off by commands between two polls (a loaded host, a slow main loop) is still charged
   * for exactly its on-time, and the off-time before a switch-on is not charged. */
  if (mask != c->lamp_mask) AccumulateDose(c, now);
  uint16_t turned_on = (uint16_t)(mask & ~c->lamp_mask);
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    if (turned_on & (1u << i)) c->on_since_ticks[i] = now;
  }
  if (mask != c->lamp_mask) board_set_lamps(mask);
  if (trigger != c->trigger) board_set_trigger(trigger);
  c->lamp_mask = mask;
  c->trigger = trigger;
}

void fw_core_drive(fw_core* c, uint32_t now) {
  if (fw_seq_running(&c->seq)) return; /* the sequencer owns the outputs */
  SetOutputs(c, c->manual_mask, false, now);
}

void fw_core_poll(fw_core* c, uint32_t now) {
  AccumulateDose(c, now);
  c->door_open = board_door_open();
  c->xsync = board_xsync_active();
  CheckSafety(c, now);
  if (!fw_seq_running(&c->seq)) {
    SetOutputs(c, c->manual_mask, false, now);
    return;
  }
  fw_seq_inputs in = {.xsync = c->xsync, .lamp_current_ma = board_lamp_current_ma()};
  fw_seq_outputs out;
  fw_seq_step(&c->seq, &in, now, &out);
  SetOutputs(c, out.lamp_mask, out.trigger, now);
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  if (out.step_done) {
    out.event.event_seq = fw_link_next_event_seq(c);
    fw_link_send(c, 0, IMPASTO_MSG_STEP_DONE, p,
                 (uint32_t)impasto_encode_step_done(&out.event, p, sizeof p));
  }
  if (out.sequence_done) {
    impasto_msg_sequence_done m = {.event_seq = fw_link_next_event_seq(c),
                                   .steps_done = c->seq.step_count};
    fw_link_send(c, 0, IMPASTO_MSG_SEQUENCE_DONE, p,
                 (uint32_t)impasto_encode_sequence_done(&m, p, sizeof p));
  }
}
