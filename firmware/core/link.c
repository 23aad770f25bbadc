/* Command dispatch with exactly-once execution: every command gets one reply carrying its
 * sequence number, and the last FW_REPLY_CACHE replies are kept so a retransmitted command
 * (its reply was lost) gets the same reply again instead of running twice. */
#include <string.h>

#include "firmware/core/board.h"
#include "firmware/core/core.h"

uint16_t fw_link_next_event_seq(fw_core* c) { return c->event_seq++; }

void fw_link_send(fw_core* c, uint8_t seq, uint8_t msg_id, const uint8_t* payload,
                  uint32_t len) {
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t n = impasto_frame_encode(seq, msg_id, payload, len, buf, sizeof buf);
  if (n == 0 || !board_link_write(buf, n)) c->tx_dropped++;
  if (seq == 0 || n == 0) return;
  fw_cached_reply* slot = &c->cache[c->cache_next];
  c->cache_next = (uint8_t)((c->cache_next + 1u) % FW_REPLY_CACHE);
  slot->seq = seq;
  slot->cmd_id = c->current_cmd_id;
  slot->len = (uint8_t)n;
  memcpy(slot->bytes, buf, n);
}

static void Nak(fw_core* c, uint8_t seq, uint8_t reason, uint8_t detail) {
  impasto_msg_nak m = {.reason = reason, .detail = detail};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, seq, IMPASTO_MSG_NAK, p, (uint32_t)impasto_encode_nak(&m, p, sizeof p));
}

static void Ack(fw_core* c, uint8_t seq) { fw_link_send(c, seq, IMPASTO_MSG_ACK, NULL, 0); }

static void SendStatus(fw_core* c, uint8_t seq, uint32_t now) {
  uint8_t inputs = (uint8_t)((c->door_open ? IMPASTO_INPUT_DOOR_OPEN : 0u) |
                             (c->xsync ? IMPASTO_INPUT_XSYNC : 0u) |
                             (c->trigger ? IMPASTO_INPUT_TRIGGER : 0u));
  impasto_msg_status m = {.state = (uint8_t)fw_core_state(c),
                          .shutdown_reason = c->shutdown_reason,
                          .shutdown_detail = c->shutdown_detail,
                          .lamp_mask = c->lamp_mask,
                          .inputs = inputs,
                          .step_index = c->seq.step_index,
                          .mcu_ticks = now,
                          .rx_frames = c->deframer.good_frames,
                          .rx_bad_frames = c->deframer.bad_frames,
                          .next_event_seq = c->event_seq,
                          .reset_cause = c->reset_cause,
                          .tx_dropped = c->tx_dropped};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, seq, IMPASTO_MSG_STATUS, p, (uint32_t)impasto_encode_status(&m, p, sizeof p));
}

static void OnIdentify(fw_core* c, uint8_t seq, const impasto_msg_identify* m) {
  /* A new host session: forget replies cached for the previous one (its seq restarts). */
  memset(c->cache, 0, sizeof c->cache);
  c->host_ok = m->protocol_version == IMPASTO_PROTOCOL_VERSION &&
               m->schema_hash == impasto_schema_hash();
  impasto_msg_identify_reply r = {.protocol_version = IMPASTO_PROTOCOL_VERSION,
                                  .schema_hash = impasto_schema_hash(),
                                  .tick_hz = IMPASTO_TICK_HZ,
                                  .firmware_version = FW_FIRMWARE_VERSION,
                                  .lamp_count = IMPASTO_LAMP_COUNT,
                                  .max_steps = IMPASTO_MAX_STEPS,
                                  .board = c->board};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, seq, IMPASTO_MSG_IDENTIFY_REPLY, p,
               (uint32_t)impasto_encode_identify_reply(&r, p, sizeof p));
}

static uint8_t OnSetLamp(fw_core* c, const impasto_msg_set_lamp* m, uint8_t* detail, uint32_t now) {
  *detail = m->lamp_index;
  if (m->lamp_index >= IMPASTO_LAMP_COUNT) return IMPASTO_NAK_BAD_LAMP;
  if (m->on > 1) return IMPASTO_NAK_BAD_LENGTH;
  if (fw_seq_running(&c->seq)) return IMPASTO_NAK_BUSY;
  uint16_t bit = (uint16_t)(1u << m->lamp_index);
  if (m->on) {
    if (!c->armed) return IMPASTO_NAK_NOT_ARMED;
    if (c->door_open) return IMPASTO_NAK_DOOR_OPEN;
    c->manual_mask |= bit;
  } else {
    c->manual_mask &= (uint16_t)~bit;
  }
  fw_core_drive(c, now);
  return 0;
}

static uint8_t OnRun(fw_core* c, const impasto_msg_run_sequence* m, uint32_t now) {
  if (!c->armed) return IMPASTO_NAK_NOT_ARMED;
  if (c->door_open) return IMPASTO_NAK_DOOR_OPEN;
  if (c->manual_mask != 0) return IMPASTO_NAK_BUSY;
  return fw_seq_start(&c->seq, m->step_count, now);
}

/* Runs one decoded command; returns 0 when it already replied, else a NAK reason. */
static uint8_t Execute(fw_core* c, const impasto_frame* f, uint8_t* detail, uint32_t now) {
  const uint8_t* p = f->payload;
  uint32_t n = f->payload_len;
  union {
    impasto_msg_identify identify;
    impasto_msg_heartbeat heartbeat;
    impasto_msg_set_lamp set_lamp;
    impasto_msg_load_step load_step;
    impasto_msg_run_sequence run;
    impasto_msg_clear_shutdown clear;
    impasto_msg_get_dose get_dose;
    impasto_msg_get_status get_status;
    impasto_msg_abort abort;
  } m;
  uint8_t out[IMPASTO_MAX_PAYLOAD];
  uint8_t err = 0;
#define FW_DECODE(name, field) \
  if (!impasto_decode_##name(p, n, &m.field)) return IMPASTO_NAK_BAD_LENGTH
  switch (f->msg_id) {
    case IMPASTO_MSG_IDENTIFY:
      FW_DECODE(identify, identify);
      OnIdentify(c, f->seq, &m.identify);
      return 0;
    case IMPASTO_MSG_GET_STATUS:
      FW_DECODE(get_status, get_status);
      SendStatus(c, f->seq, now);
      return 0;
    default:
      break;
  }
  if (impasto_msg_name(f->msg_id) == NULL || f->msg_id >= IMPASTO_MSG_ACK) {
    *detail = f->msg_id;
    return IMPASTO_NAK_UNKNOWN_ID;
  }
  if (!c->host_ok) return IMPASTO_NAK_SCHEMA_MISMATCH;
  switch (f->msg_id) {
    case IMPASTO_MSG_HEARTBEAT: {
      FW_DECODE(heartbeat, heartbeat);
      c->last_heartbeat_ticks = now;
      if (!c->shutdown) c->armed = true;
      impasto_msg_clock r = {.mcu_ticks = now, .host_time_ms = m.heartbeat.host_time_ms};
      fw_link_send(c, f->seq, IMPASTO_MSG_CLOCK, out,
                   (uint32_t)impasto_encode_clock(&r, out, sizeof out));
      return 0;
    }
    case IMPASTO_MSG_ABORT:
      FW_DECODE(abort, abort);
      fw_seq_abort(&c->seq);
      c->manual_mask = 0;
      fw_core_drive(c, now);
      break;
    case IMPASTO_MSG_CLEAR_SHUTDOWN:
      FW_DECODE(clear_shutdown, clear);
      if (m.clear.magic != IMPASTO_CLEAR_MAGIC) return IMPASTO_NAK_BAD_MAGIC;
      if (c->door_open) return IMPASTO_NAK_DOOR_OPEN;
      c->shutdown = false;
      c->shutdown_reason = IMPASTO_SHUTDOWN_NONE;
      c->shutdown_detail = 0;
      break;
    case IMPASTO_MSG_GET_DOSE: {
      FW_DECODE(get_dose, get_dose);
      uint8_t lamp = m.get_dose.lamp_index;
      *detail = lamp;
      if (lamp >= IMPASTO_LAMP_COUNT) return IMPASTO_NAK_BAD_LAMP;
      impasto_msg_dose r = {.lamp_index = lamp, .dose_ms = c->dose_ms[lamp],
                            .max_on_ms = fw_max_on_ms(lamp)};
      fw_link_send(c, f->seq, IMPASTO_MSG_DOSE, out,
                   (uint32_t)impasto_encode_dose(&r, out, sizeof out));
      return 0;
    }
    default:
      /* Everything below lights lamps or changes the plan: refused while latched. */
      if (c->shutdown) return IMPASTO_NAK_SHUT_DOWN;
      switch (f->msg_id) {
        case IMPASTO_MSG_SET_LAMP:
          FW_DECODE(set_lamp, set_lamp);
          err = OnSetLamp(c, &m.set_lamp, detail, now);
          break;
        case IMPASTO_MSG_LOAD_STEP:
          FW_DECODE(load_step, load_step);
          err = fw_seq_load(&c->seq, &m.load_step, detail);
          break;
        case IMPASTO_MSG_RUN_SEQUENCE:
          FW_DECODE(run_sequence, run);
          err = OnRun(c, &m.run, now);
          break;
        default:
          *detail = f->msg_id;
          return IMPASTO_NAK_UNKNOWN_ID;
      }
  }
#undef FW_DECODE
  if (err != 0) return err;
  Ack(c, f->seq);
  return 0;
}

void fw_link_handle(fw_core* c, const impasto_frame* f, uint32_t now) {
  if (f->seq == 0) return; /* events are never commands; nothing to answer */
  if (f->msg_id != IMPASTO_MSG_IDENTIFY) {
    for (uint8_t i = 0; i < FW_REPLY_CACHE; ++i) {
      const fw_cached_reply* r = &c->cache[i];
      if (r->len != 0 && r->seq == f->seq && r->cmd_id == f->msg_id) {
        if (!board_link_write(r->bytes, r->len)) c->tx_dropped++;
        return;
      }
    }
  }
  c->current_cmd_id = f->msg_id;
  uint8_t detail = 0;
  uint8_t reason = Execute(c, f, &detail, now);
  if (reason != 0) Nak(c, f->seq, reason, detail);
}
