#include "firmware/core/sequencer.h"

#include <string.h>

#define FW_ALL_LAMPS ((uint16_t)((1u << IMPASTO_LAMP_COUNT) - 1u))

/* 150 W halogen projectors (METHOD.md: the paper's lamp) reach a stable output within a few
 * seconds; 20 s continuous is far above one settle+exposure and well below the minutes that
 * start to warm a painting.  One value per lamp so a booth can tighten a single channel. */
static const uint32_t kMaxOnMs[IMPASTO_LAMP_COUNT] = {
    IMPASTO_MAX_ON_MS, IMPASTO_MAX_ON_MS, IMPASTO_MAX_ON_MS, IMPASTO_MAX_ON_MS, IMPASTO_MAX_ON_MS,
    IMPASTO_MAX_ON_MS, IMPASTO_MAX_ON_MS, IMPASTO_MAX_ON_MS, IMPASTO_MAX_ON_MS};

uint32_t fw_max_on_ms(uint8_t lamp) { return lamp < IMPASTO_LAMP_COUNT ? kMaxOnMs[lamp] : 0u; }

void fw_seq_init(fw_sequencer* s) {
  memset(s, 0, sizeof(*s));
  s->state = IMPASTO_STATE_IDLE;
}

uint8_t fw_seq_load(fw_sequencer* s, const impasto_msg_load_step* m, uint8_t* detail) {
  *detail = 0;
  if (fw_seq_running(s)) return IMPASTO_NAK_BUSY;
  if (m->step_index >= IMPASTO_MAX_STEPS) {
    *detail = m->step_index;
    return IMPASTO_NAK_BAD_STEP;
  }
  if ((m->lamp_mask & (uint16_t)~FW_ALL_LAMPS) != 0) {
    for (uint8_t i = IMPASTO_LAMP_COUNT; i < 16; ++i) {
      if (m->lamp_mask & (1u << i)) {
        *detail = i;
        break;
      }
    }
    return IMPASTO_NAK_BAD_LAMP;
  }
  if (m->settle_ms > FW_MAX_SETTLE_MS) *detail = 1;
  else if (m->trigger_pulse_us == 0 || m->trigger_pulse_us > FW_MAX_TRIGGER_PULSE_US) *detail = 2;
  else if (m->exposure_timeout_ms == 0 || m->exposure_timeout_ms > FW_MAX_EXPOSURE_TIMEOUT_MS)
    *detail = 3;
  if (*detail != 0) return IMPASTO_NAK_BAD_DURATION;
  /* Worst case the lamp burns settle + the whole exposure window; that must fit the
   * tightest on-time limit among the step's lamps, or the step would always trip it. */
  uint32_t worst_ms = (uint32_t)m->settle_ms + (uint32_t)m->exposure_timeout_ms;
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    if ((m->lamp_mask & (1u << i)) && worst_ms >= fw_max_on_ms(i)) {
      *detail = 4;
      return IMPASTO_NAK_BAD_DURATION;
    }
  }
  fw_step* st = &s->steps[m->step_index];
  st->lamp_mask = m->lamp_mask;
  st->settle_ms = m->settle_ms;
  st->trigger_pulse_us = m->trigger_pulse_us;
  st->exposure_timeout_ms = m->exposure_timeout_ms;
  s->loaded |= 1u << m->step_index;
  return 0;
}

static void BeginStep(fw_sequencer* s, uint32_t now) {
  s->state = IMPASTO_STATE_SETTLING;
  s->lamp_on_ticks = now;
  s->xsync_seen = false;
  s->released = false;
  s->stuck = false;
  s->xsync_ticks = 0;
  s->release_ticks = 0;
  s->trigger_ticks = 0;
  s->current_ma = 0;
  s->begin_pending = true;
  s->delayed = false;
}

uint8_t fw_seq_start(fw_sequencer* s, uint8_t count, uint32_t now) {
  if (fw_seq_running(s)) return IMPASTO_NAK_BUSY;
  if (count == 0 || count > IMPASTO_MAX_STEPS) return IMPASTO_NAK_BAD_STEP;
  uint32_t need = count == 32 ? 0xFFFFFFFFu : ((1u << count) - 1u);
  if ((s->loaded & need) != need) return IMPASTO_NAK_BAD_STEP;
  s->step_count = count;
  s->step_index = 0;
  BeginStep(s, now);
  return 0;
}

void fw_seq_abort(fw_sequencer* s) {
  s->state = IMPASTO_STATE_IDLE;
  s->begin_pending = false;
}

bool fw_seq_running(const fw_sequencer* s) { return s->state != IMPASTO_STATE_IDLE; }

uint16_t fw_seq_pending_mask(const fw_sequencer* s) {
  if (!fw_seq_running(s) || !s->begin_pending) return 0;
  return s->steps[s->step_index].lamp_mask;
}

/* Takes this call's X-sync edges: only those after the trigger edge belong to this step's
 * exposure (an edge stamped earlier was caused by something else: the previous frame's late
 * release, contact bounce before the trigger). */
static void TakeEdges(fw_sequencer* s, const fw_seq_inputs* in) {
  if (s->state != IMPASTO_STATE_TRIGGERING && s->state != IMPASTO_STATE_EXPOSING) return;
  for (uint8_t i = 0; i < in->edge_count && i < FW_SEQ_MAX_EDGES; ++i) {
    uint32_t t = in->edges[i].ticks;
    if ((int32_t)(t - s->trigger_ticks) < 0 || s->stuck) continue;
    if (in->edges[i].closed && !s->xsync_seen) {
      s->xsync_seen = true;
      s->xsync_ticks = t;
    } else if (!in->edges[i].closed && s->xsync_seen && !s->released) {
      s->released = true;
      s->release_ticks = t;
    }
  }
}

void fw_seq_step(fw_sequencer* s, const fw_seq_inputs* in, uint32_t now, fw_seq_outputs* out) {
  memset(out, 0, sizeof(*out));
  if (s->state == IMPASTO_STATE_IDLE) return;
  const fw_step* st = &s->steps[s->step_index];
  if (s->begin_pending) {
    if (!in->lamps_ready) {
      s->delayed = true;
      return; /* dark until every lamp of the step has rested */
    }
    s->begin_pending = false;
    s->lamp_on_ticks = now;
  }
  TakeEdges(s, in);
  if (s->state == IMPASTO_STATE_SETTLING &&
      now - s->lamp_on_ticks >= (uint32_t)st->settle_ms * 1000u) {
    s->state = IMPASTO_STATE_TRIGGERING;
    s->trigger_ticks = now;
    /* Sampled once the lamp has settled: the current the exposure actually sees. */
    s->current_ma = in->lamp_current_ma;
    /* A contact already closed as the trigger rises cannot report this exposure. */
    s->stuck = in->xsync;
  }
  if (s->state == IMPASTO_STATE_TRIGGERING && now - s->trigger_ticks >= st->trigger_pulse_us) {
    s->state = IMPASTO_STATE_EXPOSING;
  }
  if (s->state == IMPASTO_STATE_EXPOSING) {
    bool timed_out = now - s->trigger_ticks >= (uint32_t)st->exposure_timeout_ms * 1000u;
    bool closed_done = s->released && now - s->release_ticks >= FW_XSYNC_RELEASE_MARGIN_US;
    if (closed_done || timed_out) {
      impasto_msg_step_done* e = &out->event;
      e->step_index = s->step_index;
      e->lamp_mask = st->lamp_mask;
      e->lamp_on_ticks = s->lamp_on_ticks;
      e->trigger_ticks = s->trigger_ticks;
      e->xsync_ticks = s->xsync_seen ? s->xsync_ticks : 0u;
      e->xsync_release_ticks = s->released ? s->release_ticks : 0u;
      e->lamp_off_ticks = now;
      e->lamp_current_ma = s->current_ma;
      if (s->stuck) e->flags |= IMPASTO_STEP_XSYNC_STUCK;
      else if (!s->xsync_seen) e->flags |= IMPASTO_STEP_XSYNC_TIMEOUT;
      else if (!s->released) e->flags |= IMPASTO_STEP_XSYNC_NO_RELEASE;
      if (s->delayed) e->flags |= IMPASTO_STEP_LAMP_DELAYED;
      /* A step with lamps that drew under 50 mA in total means a blown bulb or an open
       * circuit; 50 mA is ~1 % of one 150 W lamp at 24 V (6.25 A), far above ADC noise. */
      if (st->lamp_mask != 0 && s->current_ma < 50u) e->flags |= IMPASTO_STEP_CURRENT_LOW;
      out->step_done = true;
      if (++s->step_index >= s->step_count) {
        s->state = IMPASTO_STATE_IDLE;
        out->sequence_done = true;
        return; /* lamps and trigger off */
      }
      /* Lamps off for this call whatever the next step wants: each step ends dark, so a
       * lamp shared by two steps still gets a fresh on-time and a clean event. */
      BeginStep(s, now);
      return;
    }
  }
  out->lamp_mask = st->lamp_mask;
  out->trigger = s->state == IMPASTO_STATE_TRIGGERING;
}
