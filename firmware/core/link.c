/* Command dispatch with in-order, exactly-once execution (protocol/README.md, "Link
 * semantics"): within a session only the command carrying the next expected sequence
 * number runs; a command behind it is a retransmit and gets its cached reply byte for byte
 * (or NAK STALE when it never ran), one ahead of it waits for the host to fill the gap.  An
 * IDENTIFY with a new nonce starts a new session and an ABORT jumps the sequence forward:
 * nothing sent before either can run after it. */
#include <string.h>

#include "firmware/core/board.h"
#include "firmware/core/core.h"

uint16_t fw_link_next_event_seq(fw_core* c) { return c->event_seq++; }

static bool g_no_cache; /* set while answering outside the session's sequence */

void fw_link_send(fw_core* c, uint16_t seq, uint8_t msg_id, const uint8_t* payload,
                  uint32_t len) {
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t n = impasto_frame_encode(seq, msg_id, payload, len, buf, sizeof buf);
  if (n == 0 || !board_link_write(buf, n)) c->tx_dropped++;
  if (seq == 0 || n == 0 || g_no_cache) return;
  fw_cached_reply* slot = &c->cache[seq % FW_REPLY_CACHE];
  slot->seq = seq;
  slot->cmd_id = c->current_cmd_id;
  slot->len = (uint8_t)n;
  memcpy(slot->bytes, buf, n);
}

static void Nak(fw_core* c, uint16_t seq, uint8_t reason, uint8_t detail) {
  impasto_msg_nak m = {.reason = reason, .detail = detail};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, seq, IMPASTO_MSG_NAK, p, (uint32_t)impasto_encode_nak(&m, p, sizeof p));
}

static void Ack(fw_core* c, uint16_t seq) { fw_link_send(c, seq, IMPASTO_MSG_ACK, NULL, 0); }

static void SendStatus(fw_core* c, uint16_t seq, uint32_t now) {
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
                          .tx_dropped = c->tx_dropped,
                          .lamp_current_ma = c->current_ma,
                          .outputs = (uint8_t)((c->trigger ? IMPASTO_OUTPUT_TRIGGER : 0u) |
                                               (c->lamp_power ? IMPASTO_OUTPUT_LAMP_POWER : 0u)),
                          .next_cmd_seq = c->expected_seq,
                          .epoch = c->epoch,
                          .rx_stale = c->rx_stale,
                          .rx_out_of_order = c->rx_out_of_order,
                          .xsync_faults = c->xsync_faults};
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, seq, IMPASTO_MSG_STATUS, p, (uint32_t)impasto_encode_status(&m, p, sizeof p));
}

/* A new session: a new owner.  Whatever the previous one lit goes dark, its cached replies
 * and its sequence are forgotten, and the controller must be armed again. */
static void OnIdentify(fw_core* c, uint16_t seq, const impasto_msg_identify* m, uint32_t now) {
  memset(c->cache, 0, sizeof c->cache);
  fw_core_go_dark(c, now);
  c->armed = false;
  c->epoch++;
  c->session = m->protocol_version == IMPASTO_PROTOCOL_VERSION &&
               m->schema_hash == impasto_schema_hash();
  c->session_nonce = m->session_nonce;
  c->expected_seq = impasto_next_seq(seq);
  impasto_msg_identify_reply r = {.protocol_version = IMPASTO_PROTOCOL_VERSION,
                                  .schema_hash = impasto_schema_hash(),
                                  .tick_hz = IMPASTO_TICK_HZ,
                                  .firmware_version = FW_FIRMWARE_VERSION,
                                  .lamp_count = IMPASTO_LAMP_COUNT,
                                  .max_steps = IMPASTO_MAX_STEPS,
                                  .board = c->board,
                                  .session_nonce = m->session_nonce,
                                  .epoch = c->epoch};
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
    if ((c->manual_mask & bit) == 0) {
      uint8_t err = fw_core_may_light(c, bit, now, detail);
      if (err != 0) return err;
    }
    c->manual_mask |= bit;
  } else {
    c->manual_mask &= (uint16_t)~bit;
  }
  fw_core_drive(c, now);
  return 0;
}

/* Refuses a sequence that cannot finish within the limits: a lamp whose per-switch-on limit
 * a step could exceed, or whose remaining rolling budget the whole sequence's worst case
 * (every step's settle + exposure window) could exceed.  Refusing up front spares the
 * painting the light of a capture that would be cut off half-way. */
static uint8_t CheckSequenceLimits(const fw_core* c, uint8_t count, uint8_t* detail) {
  if (count == 0 || count > IMPASTO_MAX_STEPS) return 0; /* fw_seq_start refuses it */
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    uint32_t worst_ms = 0;
    for (uint8_t k = 0; k < count; ++k) {
      const fw_step* st = &c->seq.steps[k];
      if ((st->lamp_mask & (1u << i)) == 0) continue;
      uint32_t step_ms = (uint32_t)st->settle_ms + (uint32_t)st->exposure_timeout_ms;
      *detail = i;
      if (step_ms >= c->dose.s.lamp[i].max_on_ms) return IMPASTO_NAK_BAD_DURATION;
      worst_ms += step_ms;
    }
    *detail = i;
    if (worst_ms > fw_dose_remaining_ms(&c->dose, i)) return IMPASTO_NAK_DOSE_BUDGET;
  }
  return 0;
}

static uint8_t OnRun(fw_core* c, const impasto_msg_run_sequence* m, uint8_t* detail,
                     uint32_t now) {
  if (!c->armed) return IMPASTO_NAK_NOT_ARMED;
  if (c->door_open) return IMPASTO_NAK_DOOR_OPEN;
  if (c->manual_mask != 0 || fw_seq_running(&c->seq)) return IMPASTO_NAK_BUSY;
  uint8_t err = CheckSequenceLimits(c, m->step_count, detail);
  if (err != 0) return err;
  return fw_seq_start(&c->seq, m->step_count, now);
}

static void SendDose(fw_core* c, uint16_t seq, uint8_t lamp) {
  const fw_lamp_dose* l = &c->dose.s.lamp[lamp];
  impasto_msg_dose r = {.lamp_index = lamp,
                        .dose_ms = l->total_ms,
                        .max_on_ms = l->max_on_ms,
                        .window_ms = fw_dose_window_ms(&c->dose, lamp),
                        .window_limit_ms = l->window_limit_ms,
                        .window_ceiling_ms = FW_DOSE_WINDOW_CEILING_MS,
                        .window_s = FW_DOSE_WINDOW_S,
                        .min_off_ms = l->min_off_ms,
                        .flags = c->dose.restored ? IMPASTO_DOSE_RESTORED : 0u};
  uint8_t out[IMPASTO_MAX_PAYLOAD];
  fw_link_send(c, seq, IMPASTO_MSG_DOSE, out, (uint32_t)impasto_encode_dose(&r, out, sizeof out));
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
    impasto_msg_set_dose_limit limit;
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
      OnIdentify(c, f->seq, &m.identify, now);
      return 0;
    case IMPASTO_MSG_GET_STATUS:
      FW_DECODE(get_status, get_status);
      SendStatus(c, f->seq, now);
      return 0;
    case IMPASTO_MSG_ABORT:
      /* Darkness is always allowed, in a session or not. */
      FW_DECODE(abort, abort);
      fw_core_go_dark(c, now);
      if (c->session) c->epoch++;
      Ack(c, f->seq);
      return 0;
    default:
      break;
  }
  if (impasto_msg_name(f->msg_id) == NULL || f->msg_id >= IMPASTO_MSG_ACK) {
    *detail = (uint8_t)f->msg_id;
    return IMPASTO_NAK_UNKNOWN_ID;
  }
  if (!c->session) return IMPASTO_NAK_SCHEMA_MISMATCH;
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
      SendDose(c, f->seq, lamp);
      return 0;
    }
    case IMPASTO_MSG_SET_DOSE_LIMIT:
      /* Allowed while shut down: every limit stays within the compiled ceilings. */
      FW_DECODE(set_dose_limit, limit);
      err = fw_dose_set_limits(&c->dose, &m.limit, detail);
      break;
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
          err = OnRun(c, &m.run, detail, now);
          break;
        default:
          *detail = (uint8_t)f->msg_id;
          return IMPASTO_NAK_UNKNOWN_ID;
      }
  }
#undef FW_DECODE
  if (err != 0) return err;
  Ack(c, f->seq);
  return 0;
}

static void Run(fw_core* c, const impasto_frame* f, uint32_t now) {
  c->current_cmd_id = f->msg_id;
  uint8_t detail = 0;
  uint8_t reason = Execute(c, f, &detail, now);
  if (reason != 0) Nak(c, f->seq, reason, detail);
}

/* Answers without executing or caching: a NAK for a command that is not this session's
 * next, or a reply outside any session. */
static void NakUncached(fw_core* c, uint16_t seq, uint8_t reason, uint8_t detail) {
  g_no_cache = true;
  Nak(c, seq, reason, detail);
  g_no_cache = false;
}

void fw_link_handle(fw_core* c, const impasto_frame* f, uint32_t now) {
  if (f->seq == 0) return; /* events are never commands; nothing to answer */
  const fw_cached_reply* slot = &c->cache[f->seq % FW_REPLY_CACHE];
  bool cached = slot->len != 0 && slot->seq == f->seq && slot->cmd_id == f->msg_id;
  if (f->msg_id == IMPASTO_MSG_IDENTIFY) {
    /* The same session's IDENTIFY again (its reply was lost): the cached reply.  Any other
     * IDENTIFY starts a new session, at whatever seq the host chose. */
    impasto_msg_identify id;
    if (cached && impasto_decode_identify(f->payload, f->payload_len, &id) && c->session &&
        id.session_nonce == c->session_nonce) {
      c->rx_stale++;
      if (!board_link_write(slot->bytes, slot->len)) c->tx_dropped++;
      return;
    }
    Run(c, f, now);
    return;
  }
  if (!c->session) {
    /* No session: status and ABORT are answered (they light nothing), the rest refused. */
    g_no_cache = true;
    Run(c, f, now);
    g_no_cache = false;
    return;
  }
  int32_t d = impasto_seq_diff(f->seq, c->expected_seq);
  if (d == 0) {
    c->expected_seq = impasto_next_seq(f->seq);
    Run(c, f, now);
    return;
  }
  if (d < 0) {
    /* Behind: a retransmit.  Its cached reply if it ran; if it never ran (an ABORT or a gap
     * skipped it) it never will. */
    c->rx_stale++;
    if (cached && d >= -(int32_t)FW_REPLY_CACHE) {
      if (!board_link_write(slot->bytes, slot->len)) c->tx_dropped++;
    } else {
      NakUncached(c, f->seq, IMPASTO_NAK_STALE, (uint8_t)f->msg_id);
    }
    return;
  }
  if (f->msg_id == IMPASTO_MSG_ABORT && d <= FW_ABORT_MAX_JUMP) {
    /* An ABORT does not wait for the commands before it: it runs now, and they, skipped,
     * can never run after it (a late SET_LAMP must not relight what ABORT put out). */
    c->expected_seq = impasto_next_seq(f->seq);
    Run(c, f, now);
    return;
  }
  if (f->msg_id == IMPASTO_MSG_HEARTBEAT) {
    /* Ahead of a gap, a heartbeat is still proof that the host is alive (its only other
     * effect, arming, waits for its turn): a lossy link must not starve the heartbeat
     * rule while the host refills the gap. */
    if (c->armed) c->last_heartbeat_ticks = now;
  }
  c->rx_out_of_order++; /* dropped: the host re-sends from the gap, in order */
}
