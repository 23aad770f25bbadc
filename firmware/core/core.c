#include "firmware/core/core.h"

#include <string.h>

#include "firmware/core/board.h"

static uint8_t Popcount9(uint16_t mask) {
  uint8_t n = 0;
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) n = (uint8_t)(n + ((mask >> i) & 1u));
  return n;
}

void fw_core_init(fw_core* c, uint8_t board, uint8_t reset_cause, uint32_t now) {
  /* Outputs first: whatever happens below, nothing is lit and lamp power is off. */
  board_set_lamps(0);
  board_set_trigger(false);
  board_lamp_power(false);
  memset(c, 0, sizeof(*c));
  fw_seq_init(&c->seq);
  impasto_deframer_init(&c->deframer);
  fw_dose_init(&c->dose, board_persist_region(FW_DOSE_PERSIST_BYTES), now);
  c->board = board;
  c->reset_cause = reset_cause;
  c->last_poll_ticks = now;
  c->expected_seq = 1;
  impasto_msg_starting m = {.event_seq = fw_link_next_event_seq(c), .reset_cause = reset_cause};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, 0, IMPASTO_MSG_STARTING, p, (uint32_t)impasto_encode_starting(&m, p, sizeof p));
  /* A watchdog reset means the main loop hung with outputs in an unknown state; a brown-out
   * means the supply sagged (the lamp supply may share it); a reset nobody can name may be
   * either.  A person must look at the booth before anything lights again. */
  if (reset_cause == IMPASTO_RESET_WATCHDOG) {
    fw_core_shutdown(c, IMPASTO_SHUTDOWN_WATCHDOG_RESET, 0, now);
  } else if (reset_cause == IMPASTO_RESET_BROWNOUT) {
    fw_core_shutdown(c, IMPASTO_SHUTDOWN_BROWNOUT_RESET, 0, now);
  } else if (reset_cause == IMPASTO_RESET_UNKNOWN) {
    fw_core_shutdown(c, IMPASTO_SHUTDOWN_UNKNOWN_RESET, 0, now);
  }
}

impasto_state fw_core_state(const fw_core* c) {
  if (c->shutdown) return IMPASTO_STATE_SHUTDOWN;
  if (fw_seq_running(&c->seq)) return c->seq.state;
  if (c->manual_mask != 0) return IMPASTO_STATE_MANUAL;
  return IMPASTO_STATE_IDLE;
}

bool fw_core_lamp_power(const fw_core* c) { return c->lamp_power; }

/* Adds the time since the last accounting to each lit lamp's dose (ms with a us remainder,
 * so no time is lost however often it runs) and advances the rolling window. */
static void AccumulateDose(fw_core* c, uint32_t now) {
  /* A time stamp older than the last accounting (a command stamped before a poll that ran
   * first) adds nothing rather than wrapping to ~71 minutes. */
  if ((int32_t)(now - c->last_poll_ticks) <= 0) return;
  uint32_t dt_us = now - c->last_poll_ticks;
  c->last_poll_ticks = now;
  fw_dose_advance(&c->dose, c->lamp_mask, dt_us);
}

void fw_core_shutdown(fw_core* c, uint8_t reason, uint8_t detail, uint32_t now) {
  uint16_t before = c->lamp_mask;
  board_set_lamps(0);
  board_set_trigger(false);
  board_lamp_power(false);
  AccumulateDose(c, now);
  fw_dose_switched(&c->dose, 0, c->lamp_mask, now);
  c->lamp_mask = 0;
  c->trigger = false;
  c->lamp_power = false;
  c->manual_mask = 0;
  c->armed = false;
  fw_seq_abort(&c->seq);
  fw_dose_store(&c->dose);
  if (c->shutdown) return; /* latched already: keep the first reason */
  c->shutdown = true;
  c->shutdown_reason = reason;
  c->shutdown_detail = detail;
  impasto_msg_shutdown m = {.event_seq = fw_link_next_event_seq(c), .reason = reason,
                            .detail = detail, .mcu_ticks = now, .lamp_mask_before = before};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, 0, IMPASTO_MSG_SHUTDOWN, p, (uint32_t)impasto_encode_shutdown(&m, p, sizeof p));
}

uint8_t fw_core_may_light(const fw_core* c, uint16_t mask, uint32_t now, uint8_t* detail) {
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    if ((mask & (1u << i)) == 0) continue;
    *detail = i;
    if (fw_dose_remaining_ms(&c->dose, i) == 0) return IMPASTO_NAK_DOSE_BUDGET;
    if (!fw_dose_rested(&c->dose, i, now)) return IMPASTO_NAK_LAMP_RESTING;
  }
  return 0;
}

/* Lamp current against what the commanded lamps can draw (core.h, "Lamp current
 * monitor").  Runs on every poll, whatever the state: a lamp stuck on while idle is found
 * as fast as one stuck during a sequence. */
static void CheckCurrent(fw_core* c, uint32_t now) {
  uint32_t ma = c->current_ma;
  uint8_t lit = Popcount9(c->lamp_mask);
  uint32_t detail = ma / 100u > 255u ? 255u : ma / 100u;
  if (lit == 0 && ma > FW_STUCK_MA) {
    if (!c->stuck_pending) {
      c->stuck_pending = true;
      c->stuck_since_ticks = now;
    } else if (now - c->stuck_since_ticks >= FW_STUCK_DEBOUNCE_US) {
      fw_core_shutdown(c, IMPASTO_SHUTDOWN_LAMP_STUCK_ON, (uint8_t)detail, now);
      return;
    }
  } else {
    c->stuck_pending = false;
  }
  uint32_t band = lit * FW_LAMP_NOMINAL_MA * 5u / 4u + FW_LAMP_NOMINAL_MA / 2u;
  if (lit > 0 && ma > band) {
    if (!c->over_pending) {
      c->over_pending = true;
      c->over_since_ticks = now;
    } else if (now - c->over_since_ticks >= FW_OVERCURRENT_DEBOUNCE_US) {
      fw_core_shutdown(c, IMPASTO_SHUTDOWN_OVERCURRENT, (uint8_t)detail, now);
    }
  } else {
    c->over_pending = false;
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
    if ((c->lamp_mask & (1u << i)) == 0) continue;
    if (now - c->dose.on_since_ticks[i] > c->dose.s.lamp[i].max_on_ms * 1000u) {
      fw_core_shutdown(c, IMPASTO_SHUTDOWN_MAX_ON_TIME, i, now);
      return;
    }
    if (fw_dose_remaining_ms(&c->dose, i) == 0) {
      fw_core_shutdown(c, IMPASTO_SHUTDOWN_DOSE_BUDGET, i, now);
      return;
    }
  }
  CheckCurrent(c, now);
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
  uint16_t turned_off = (uint16_t)(c->lamp_mask & ~mask);
  fw_dose_switched(&c->dose, turned_on, turned_off, now);
  if (mask != c->lamp_mask) board_set_lamps(mask);
  if (trigger != c->trigger) board_set_trigger(trigger);
  c->lamp_mask = mask;
  c->trigger = trigger;
}

void fw_core_drive(fw_core* c, uint32_t now) {
  if (fw_seq_running(&c->seq)) return; /* the sequencer owns the outputs */
  SetOutputs(c, c->manual_mask, false, now);
}

void fw_core_go_dark(fw_core* c, uint32_t now) {
  fw_seq_abort(&c->seq);
  c->manual_mask = 0;
  SetOutputs(c, 0, false, now);
}

/* Lamp power is on only while a host is armed and nothing forbids light; it is pulsed on
 * every poll, so it also drops when this loop stops running (board.h). */
static void DriveLampPower(fw_core* c) {
  c->lamp_power = !c->shutdown && c->armed && !c->door_open;
  board_lamp_power(c->lamp_power);
}

void fw_core_poll(fw_core* c, uint32_t now) {
  AccumulateDose(c, now);
  c->door_open = board_door_open();
  c->xsync = board_xsync_active();
  c->current_ma = board_lamp_current_ma();
  fw_seq_inputs in;
  memset(&in, 0, sizeof in);
  board_edge edge;
  while (board_xsync_pop_edge(&edge)) {
    /* Drain every edge whatever the state (a full queue would lose the next exposure's);
     * the sequencer keeps those that belong to its exposure. */
    if (in.edge_count < FW_SEQ_MAX_EDGES) {
      in.edges[in.edge_count].ticks = edge.ticks;
      in.edges[in.edge_count].closed = edge.closed;
      in.edge_count++;
    }
  }
  CheckSafety(c, now);
  DriveLampPower(c);
  if (!fw_seq_running(&c->seq)) {
    SetOutputs(c, c->manual_mask, false, now);
    fw_dose_store(&c->dose);
    return;
  }
  in.xsync = c->xsync;
  in.lamp_current_ma = c->current_ma;
  uint8_t detail = 0;
  in.lamps_ready = fw_core_may_light(c, fw_seq_pending_mask(&c->seq), now, &detail) == 0;
  fw_seq_outputs out;
  fw_seq_step(&c->seq, &in, now, &out);
  SetOutputs(c, out.lamp_mask, out.trigger, now);
  fw_dose_store(&c->dose);
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  if (out.step_done) {
    if (out.event.flags & IMPASTO_STEP_XSYNC_FAULTS) c->xsync_faults++;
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

void fw_core_rx(fw_core* c, const uint8_t* data, uint32_t len, uint32_t now) {
  impasto_frame f;
  for (uint32_t i = 0; i < len; ++i) {
    if (impasto_deframer_push(&c->deframer, data[i], &f) == IMPASTO_DEFRAME_OK) {
      fw_link_handle(c, &f, now);
    }
  }
}
