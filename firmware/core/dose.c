#include "firmware/core/dose.h"

#include <stddef.h>
#include <string.h>

#define FW_DOSE_MAGIC 0x444F5345u /* "DOSE" */
/* The layout is part of the magic: a firmware with another layout starts from zero rather
 * than misread another build's counters. */
#define FW_DOSE_LAYOUT_MAGIC (FW_DOSE_MAGIC ^ (uint32_t)sizeof(fw_dose_state))

static uint32_t Checksum(const fw_dose_state* s) {
  /* FNV-1a 32 (the schema hash's function) over every byte before the checksum. */
  const uint8_t* p = (const uint8_t*)s;
  uint32_t h = 2166136261u;
  for (size_t i = 0; i < offsetof(fw_dose_state, checksum); ++i) {
    h ^= p[i];
    h *= 16777619u;
  }
  return h;
}

static bool Valid(const fw_dose_state* s) {
  if (s->magic != FW_DOSE_LAYOUT_MAGIC || s->checksum != Checksum(s)) return false;
  if (s->bucket >= FW_DOSE_BUCKETS || s->bucket_elapsed_us >= FW_DOSE_BUCKET_S * 1000000u) {
    return false;
  }
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    const fw_lamp_dose* l = &s->lamp[i];
    /* Limits outside the compiled bounds mean a corrupt copy, whatever its checksum. */
    if (l->window_limit_ms > FW_DOSE_WINDOW_CEILING_MS || l->max_on_ms > FW_MAX_ON_CEILING_MS ||
        l->min_off_ms < FW_MIN_OFF_FLOOR_MS || l->min_off_ms > FW_MIN_OFF_MAX_MS ||
        l->rem_us >= 1000u) {
      return false;
    }
  }
  return true;
}

static fw_dose_state* Slot(const fw_dose* d, int i) {
  return (fw_dose_state*)d->region + i;
}

void fw_dose_init(fw_dose* d, void* region, uint32_t now) {
  memset(d, 0, sizeof(*d));
  d->region = region;
  const fw_dose_state* best = NULL;
  if (region != NULL) {
    for (int i = 0; i < 2; ++i) {
      const fw_dose_state* s = Slot(d, i);
      if (Valid(s) && (best == NULL || (int32_t)(s->generation - best->generation) > 0)) best = s;
    }
  }
  if (best != NULL) {
    d->s = *best;
    d->restored = true;
  } else {
    d->s.magic = FW_DOSE_LAYOUT_MAGIC;
    for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
      d->s.lamp[i].window_limit_ms = FW_DOSE_WINDOW_CEILING_MS;
      d->s.lamp[i].max_on_ms = FW_MAX_ON_CEILING_MS;
      d->s.lamp[i].min_off_ms = FW_MIN_OFF_FLOOR_MS;
    }
    d->dirty = true;
  }
  /* A reset switched every lamp off: the rest starts now. */
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    d->off_since_ticks[i] = now;
    d->ever_off[i] = d->restored;
  }
  fw_dose_store(d);
}

void fw_dose_store(fw_dose* d) {
  if (!d->dirty || d->region == NULL) return;
  d->s.generation++;
  d->s.checksum = Checksum(&d->s);
  /* Write the copy that is not the newest valid one, so a reset during this memcpy leaves
   * the other copy whole: slot = generation parity alternates between the two. */
  memcpy(Slot(d, (int)(d->s.generation & 1u)), &d->s, sizeof d->s);
  d->dirty = false;
}

void fw_dose_advance(fw_dose* d, uint16_t lit_mask, uint32_t dt_us) {
  if (dt_us == 0) return;
  const uint32_t bucket_us = FW_DOSE_BUCKET_S * 1000000u;
  /* Split dt at bucket boundaries so each bucket gets exactly its share. */
  while (dt_us > 0) {
    uint32_t room = bucket_us - d->s.bucket_elapsed_us;
    uint32_t part = dt_us < room ? dt_us : room;
    for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
      if ((lit_mask & (1u << i)) == 0) continue;
      fw_lamp_dose* l = &d->s.lamp[i];
      uint32_t us = l->rem_us + part;
      l->total_ms += us / 1000u;
      l->bucket_ms[d->s.bucket] += us / 1000u;
      l->rem_us = us % 1000u;
      d->dirty = true;
    }
    d->s.bucket_elapsed_us += part;
    dt_us -= part;
    if (d->s.bucket_elapsed_us >= bucket_us) {
      d->s.bucket = (d->s.bucket + 1u) % FW_DOSE_BUCKETS;
      d->s.bucket_elapsed_us = 0;
      for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) d->s.lamp[i].bucket_ms[d->s.bucket] = 0;
      d->dirty = true;
    }
  }
  /* Idle time is persisted only at bucket boundaries (above) and with on-time: a reset while
   * dark then forgets at most one bucket's idle time, which only makes the window stricter. */
}

uint32_t fw_dose_window_ms(const fw_dose* d, uint8_t lamp) {
  if (lamp >= IMPASTO_LAMP_COUNT) return 0;
  uint32_t sum = 0;
  for (uint32_t b = 0; b < FW_DOSE_BUCKETS; ++b) sum += d->s.lamp[lamp].bucket_ms[b];
  return sum;
}

uint32_t fw_dose_remaining_ms(const fw_dose* d, uint8_t lamp) {
  if (lamp >= IMPASTO_LAMP_COUNT) return 0;
  uint32_t used = fw_dose_window_ms(d, lamp);
  uint32_t limit = d->s.lamp[lamp].window_limit_ms;
  return used >= limit ? 0u : limit - used;
}

bool fw_dose_rested(const fw_dose* d, uint8_t lamp, uint32_t now) {
  if (lamp >= IMPASTO_LAMP_COUNT) return false;
  if (!d->ever_off[lamp]) return true; /* never lit since power-up */
  return now - d->off_since_ticks[lamp] >= d->s.lamp[lamp].min_off_ms * 1000u;
}

void fw_dose_switched(fw_dose* d, uint16_t turned_on, uint16_t turned_off, uint32_t now) {
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    if (turned_on & (1u << i)) d->on_since_ticks[i] = now;
    if (turned_off & (1u << i)) {
      d->off_since_ticks[i] = now;
      d->ever_off[i] = true;
    }
  }
}

uint8_t fw_dose_set_limits(fw_dose* d, const impasto_msg_set_dose_limit* m, uint8_t* detail) {
  *detail = m->lamp_index;
  if (m->lamp_index >= IMPASTO_LAMP_COUNT && m->lamp_index != IMPASTO_ALL_LAMPS) {
    return IMPASTO_NAK_BAD_LAMP;
  }
  if (m->window_limit_ms > FW_DOSE_WINDOW_CEILING_MS) {
    *detail = 1;
    return IMPASTO_NAK_ABOVE_CEILING;
  }
  if (m->max_on_ms > FW_MAX_ON_CEILING_MS) {
    *detail = 2;
    return IMPASTO_NAK_ABOVE_CEILING;
  }
  /* A shorter rest than the floor is a limit "above the ceiling" in the same sense: it would
   * allow more light (more switch-ons) than the firmware's own rule. */
  if (m->min_off_ms < FW_MIN_OFF_FLOOR_MS) {
    *detail = 3;
    return IMPASTO_NAK_ABOVE_CEILING;
  }
  if (m->min_off_ms > FW_MIN_OFF_MAX_MS || m->max_on_ms == 0) {
    *detail = m->max_on_ms == 0 ? 2 : 3;
    return IMPASTO_NAK_BAD_DURATION;
  }
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    if (m->lamp_index != IMPASTO_ALL_LAMPS && m->lamp_index != i) continue;
    d->s.lamp[i].window_limit_ms = m->window_limit_ms;
    d->s.lamp[i].max_on_ms = m->max_on_ms;
    d->s.lamp[i].min_off_ms = m->min_off_ms;
  }
  d->dirty = true;
  fw_dose_store(d);
  return 0;
}
