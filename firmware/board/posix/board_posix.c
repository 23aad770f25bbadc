/* board.h for a Linux process: pins are fields of g_pins, the clock is CLOCK_MONOTONIC.
 * board_link_write is in link_posix.c. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "firmware/board/posix/board_posix.h"
#include "firmware/core/board.h"
#include "protocol/messages.h"

#define POSIX_LAMP_BITS ((uint16_t)((1u << IMPASTO_LAMP_COUNT) - 1u))

posix_pins g_pins = {.xsync_mode = POSIX_XSYNC_NORMAL,
                     .xsync_delay_us = 2000,
                     .xsync_len_us = 50000,
                     .ma_per_lamp = 6250,
                     .link_fd = -1};

/* BKPSRAM stand-in: survives `reset`, `brownout` and watchdog resets within the process
 * (only fw_core_init runs again); `--persist FILE` carries it across runs. */
static _Alignas(8) uint8_t g_persist[POSIX_PERSIST_BYTES];
static uint8_t g_persist_saved[POSIX_PERSIST_BYTES]; /* as last written to the file */

uint32_t board_now_ticks(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  uint64_t us = (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
  return (uint32_t)us; /* wraps like the MCU's 32-bit counter */
}

void board_set_lamps(uint16_t mask) {
  g_pins.lamps = (uint16_t)(mask & POSIX_LAMP_BITS);
  g_pins.lamp_writes++;
}

/* The edges the current camera model produces after a trigger edge: offsets from the edge
 * and levels, in order. */
static int XsyncEdges(uint32_t offset_us[2], bool closed[2]) {
  if (g_pins.xsync_mode == POSIX_XSYNC_NEVER || g_pins.xsync_mode == POSIX_XSYNC_STUCK ||
      g_pins.trigger_missed) {
    return 0;
  }
  offset_us[0] = g_pins.xsync_delay_us;
  closed[0] = true;
  if (g_pins.xsync_mode == POSIX_XSYNC_NORELEASE) return 1;
  offset_us[1] = g_pins.xsync_delay_us + g_pins.xsync_len_us;
  closed[1] = false;
  return 2;
}

static void XsyncCarry(board_edge e) {
  if (g_pins.xsync_carry_len == sizeof g_pins.xsync_carry / sizeof g_pins.xsync_carry[0]) {
    /* Full (the core has not popped for several triggers): the oldest is lost, as an EXTI
     * queue overflows. */
    memmove(&g_pins.xsync_carry[0], &g_pins.xsync_carry[1],
            sizeof g_pins.xsync_carry - sizeof g_pins.xsync_carry[0]);
    g_pins.xsync_carry_len--;
  }
  g_pins.xsync_carry[g_pins.xsync_carry_len++] = e;
}

void board_set_trigger(bool active) {
  if (active && !g_pins.trigger) {
    uint32_t now = board_now_ticks();
    /* A new edge restarts the camera: the previous trigger's edges that had happened by
     * now are still reported, the rest never happen. */
    if (g_pins.trigger_seen) {
      uint32_t offset_us[2];
      bool closed[2];
      int n = XsyncEdges(offset_us, closed);
      uint32_t since = now - g_pins.trigger_rise_ticks;
      for (int k = g_pins.xsync_popped; k < n && since >= offset_us[k]; k++) {
        XsyncCarry((board_edge){g_pins.trigger_rise_ticks + offset_us[k], closed[k]});
      }
    }
    g_pins.trigger_rise_ticks = now;
    g_pins.trigger_seen = true;
    g_pins.xsync_popped = 0;
    g_pins.trigger_pulses++;
    g_pins.trigger_lit_mask = posix_lit_mask(now);
    g_pins.trigger_missed = g_pins.xsync_skip > 0;
    if (g_pins.trigger_missed) g_pins.xsync_skip--;
  }
  g_pins.trigger = active;
}

bool board_xsync_active(void) {
  switch (g_pins.xsync_mode) {
    case POSIX_XSYNC_STUCK:
      return true;
    case POSIX_XSYNC_NEVER:
      return false;
    case POSIX_XSYNC_NORMAL:
    case POSIX_XSYNC_NORELEASE:
      break;
  }
  if (!g_pins.trigger_seen || g_pins.trigger_missed) return false;
  uint32_t since = board_now_ticks() - g_pins.trigger_rise_ticks;
  if (since < g_pins.xsync_delay_us) return false;
  return g_pins.xsync_mode == POSIX_XSYNC_NORELEASE ||
         since - g_pins.xsync_delay_us < g_pins.xsync_len_us;
}

/* Edges are synthesised from the model at their exact ticks, never by sampling the level,
 * as the F405's EXTI timestamps them: a slow main loop still gets exact edge times. */
bool board_xsync_pop_edge(board_edge* out) {
  if (g_pins.xsync_carry_len > 0) {
    *out = g_pins.xsync_carry[0];
    g_pins.xsync_carry_len--;
    memmove(&g_pins.xsync_carry[0], &g_pins.xsync_carry[1],
            g_pins.xsync_carry_len * sizeof g_pins.xsync_carry[0]);
    return true;
  }
  if (!g_pins.trigger_seen) return false;
  uint32_t offset_us[2];
  bool closed[2];
  int n = XsyncEdges(offset_us, closed);
  int k = g_pins.xsync_popped;
  if (k >= n || board_now_ticks() - g_pins.trigger_rise_ticks < offset_us[k]) return false;
  *out = (board_edge){g_pins.trigger_rise_ticks + offset_us[k], closed[k]};
  g_pins.xsync_popped++;
  return true;
}

bool board_door_open(void) { return g_pins.door_open; }

/* One pulse per call while enabled; the monostable holds the relay RELAY_HOLD_US after the
 * last one.  A call with false holds the pin low: the relay drops at once. */
void board_lamp_power(bool enable) {
  if (enable) {
    g_pins.relay_pulse_ticks = board_now_ticks();
    g_pins.relay_pulsed = true;
    g_pins.relay_pulses++;
  } else {
    g_pins.relay_pulsed = false;
  }
}

bool posix_relay_on(uint32_t now) {
  if (g_pins.relay_pulsed && now - g_pins.relay_pulse_ticks >= RELAY_HOLD_US) {
    g_pins.relay_pulsed = false; /* latched off: a pulse 71.6 min old must not look fresh */
  }
  return g_pins.relay_pulsed;
}

uint16_t posix_lit_mask(uint32_t now) {
  if (!posix_relay_on(now)) return 0;
  return (uint16_t)((g_pins.lamps | g_pins.stuck_mask) & POSIX_LAMP_BITS);
}

uint16_t board_lamp_current_ma(void) {
  uint32_t lit = 0;
  for (uint16_t m = posix_lit_mask(board_now_ticks()); m != 0; m &= (uint16_t)(m - 1u)) lit++;
  uint32_t ma = lit * g_pins.ma_per_lamp;
  return (uint16_t)(ma > 0xFFFFu ? 0xFFFFu : ma);
}

void* board_persist_region(size_t bytes) { return bytes <= sizeof g_persist ? g_persist : NULL; }

void posix_board_reset(uint32_t now) {
  g_pins.lamps = 0; /* pins at their reset level: not a write by the core */
  g_pins.trigger = false;
  g_pins.relay_pulsed = false;
  /* Edges before the reset went to an EXTI queue that no longer exists; later ones of the
   * same exposure are still captured. */
  g_pins.xsync_carry_len = 0;
  if (g_pins.trigger_seen) {
    uint32_t offset_us[2];
    bool closed[2];
    int n = XsyncEdges(offset_us, closed);
    uint32_t since = now - g_pins.trigger_rise_ticks;
    while (g_pins.xsync_popped < n && since >= offset_us[g_pins.xsync_popped]) {
      g_pins.xsync_popped++;
    }
  }
}

void posix_persist_load(const char* path) {
  /* Uninitialised SRAM: a fixed xorshift32 pattern, so the core's checksum is what decides
   * (all zeros could hide a validation that only checks a magic of zero). */
  uint32_t x = 0x2545F491u;
  for (size_t i = 0; i < sizeof g_persist; i++) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    g_persist[i] = (uint8_t)x;
  }
  if (path != NULL) {
    FILE* f = fopen(path, "rb");
    if (f != NULL) {
      uint8_t buf[sizeof g_persist + 1];
      size_t n = fread(buf, 1, sizeof buf, f);
      fclose(f);
      if (n == sizeof g_persist) memcpy(g_persist, buf, sizeof g_persist);
      else fprintf(stderr, "impasto-fw-sim: %s is %zu bytes, not %zu: ignored\n", path, n,
                   sizeof g_persist);
    }
  }
  memcpy(g_persist_saved, g_persist, sizeof g_persist);
}

bool posix_persist_save(const char* path) {
  if (path == NULL || memcmp(g_persist_saved, g_persist, sizeof g_persist) == 0) return true;
  char tmp[4096];
  if (snprintf(tmp, sizeof tmp, "%s.tmp", path) >= (int)sizeof tmp) return false;
  FILE* f = fopen(tmp, "wb");
  if (f == NULL) return false;
  bool ok = fwrite(g_persist, 1, sizeof g_persist, f) == sizeof g_persist;
  ok = fclose(f) == 0 && ok;
  ok = ok && rename(tmp, path) == 0;
  if (ok) memcpy(g_persist_saved, g_persist, sizeof g_persist);
  return ok;
}
