/* The control socket's commands and the simulated MCU faults (resets, hangs). */
#define _POSIX_C_SOURCE 200809L
#include "firmware/board/posix/sim_posix.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "firmware/board/posix/board_posix.h"
#include "firmware/core/board.h"
#include "protocol/messages.h"

/* Longest accepted `hang`, camera delay and shutter time: beyond these it is a typo. */
#define MAX_HANG_MS 600000u
#define MAX_XSYNC_US 10000000u

void posix_sim_reset(posix_sim* s, uint8_t cause, uint32_t now) {
  /* A hung core read nothing: what the host sent meanwhile went to an RX ring the reset
   * clears. */
  if (s->hung) posix_link_rx_discard();
  s->hung = false;
  posix_board_reset(now);
  fw_core_init(s->core, IMPASTO_BOARD_POSIX, cause, now);
}

void posix_sim_step(posix_sim* s, uint32_t now) {
  if (!s->hung) return;
  uint32_t elapsed = now - s->hang_start_ticks;
  if (s->hang_us > POSIX_WATCHDOG_US) {
    if (elapsed >= POSIX_WATCHDOG_US) posix_sim_reset(s, IMPASTO_RESET_WATCHDOG, now);
  } else if (elapsed >= s->hang_us) {
    s->hung = false; /* the bytes buffered meanwhile arrive at once, as from a full RX ring */
  }
}

/* Whole-token decimal, no sign, at most `max`. */
static bool ParseU32(const char* s, uint32_t max, uint32_t* out) {
  if (s == NULL || *s < '0' || *s > '9') return false;
  char* end;
  errno = 0;
  unsigned long v = strtoul(s, &end, 10);
  if (errno != 0 || *end != '\0' || v > max) return false;
  *out = (uint32_t)v;
  return true;
}

static bool ParseRate(const char* s, double* out) {
  if (s == NULL || *s == '\0') return false;
  char* end;
  double v = strtod(s, &end);
  if (*end != '\0' || !isfinite(v) || v < 0.0 || v > 1.0) return false;
  *out = v;
  return true;
}

static void Get(posix_sim* s, uint32_t now, char* reply, size_t cap) {
  const fw_core* c = s->core;
  snprintf(reply, cap,
           "lamps=0x%03x trigger=%d door=%d state=%d reason=%d pulses=%u writes=%u relay=%d "
           "current=%u stuck=0x%03x hung=%d drop=%u dup=%u reorder=%u corrupt=%u lit=0x%03x "
           "power=%d tx_dropped=%u trig_lit=0x%03x trig_ticks=%u xsync_skip=%u\n",
           g_pins.lamps, g_pins.trigger, g_pins.door_open, (int)fw_core_state(c),
           c->shutdown_reason, g_pins.trigger_pulses, g_pins.lamp_writes,
           posix_relay_on(now), board_lamp_current_ma(), g_pins.stuck_mask, s->hung,
           posix_link_injected(POSIX_FAULT_DROP), posix_link_injected(POSIX_FAULT_DUP),
           posix_link_injected(POSIX_FAULT_REORDER), posix_link_injected(POSIX_FAULT_CORRUPT),
           posix_lit_mask(now), fw_core_lamp_power(c), g_pins.tx_dropped,
           g_pins.trigger_lit_mask, g_pins.trigger_rise_ticks, g_pins.xsync_skip);
}

/* Returns NULL when done, else the error text. */
static const char* Xsync(char** arg, int n) {
  if (n == 2 && strcmp(arg[1], "never") == 0) {
    g_pins.xsync_mode = POSIX_XSYNC_NEVER;
  } else if (n == 2 && strcmp(arg[1], "stuck") == 0) {
    g_pins.xsync_mode = POSIX_XSYNC_STUCK;
  } else if (n == 2 && strcmp(arg[1], "norelease") == 0) {
    g_pins.xsync_mode = POSIX_XSYNC_NORELEASE;
  } else if (n >= 2 && strcmp(arg[1], "skip") == 0) {
    /* Not a mode: the next N edges are missed, then the mode in force applies again. */
    uint32_t count;
    if (n != 3 || !ParseU32(arg[2], 1000u, &count)) return "xsync skip takes N (0-1000)";
    g_pins.xsync_skip = count;
  } else {
    uint32_t delay_us, len_us = g_pins.xsync_len_us;
    if (n < 2 || n > 3 || !ParseU32(arg[1], MAX_XSYNC_US, &delay_us) ||
        (n == 3 && !ParseU32(arg[2], MAX_XSYNC_US, &len_us))) {
      return "xsync takes never, stuck, norelease, skip N or DELAY_US [LEN_US] (0-10000000)";
    }
    g_pins.xsync_mode = POSIX_XSYNC_NORMAL;
    g_pins.xsync_delay_us = delay_us;
    g_pins.xsync_len_us = len_us;
  }
  return NULL;
}

static const char* Link(char** arg, int n) {
  if (n == 2 && strcmp(arg[1], "off") == 0) {
    posix_link_faults_off();
    return NULL;
  }
  double rate;
  if (n == 3 && ParseRate(arg[2], &rate)) {
    for (int f = 0; f < POSIX_FAULT_COUNT; f++) {
      if (strcmp(arg[1], posix_fault_name((posix_fault)f)) == 0) {
        posix_link_set_rate((posix_fault)f, rate);
        return NULL;
      }
    }
  }
  return "link takes off, or drop|dup|reorder|corrupt RATE (a fraction 0-1)";
}

void posix_control(posix_sim* s, char* line, uint32_t now, char* reply, size_t cap) {
  char* arg[4];
  int n = 0;
  char* save = NULL;
  for (char* t = strtok_r(line, " \t\r", &save); t != NULL && n < 4;
       t = strtok_r(NULL, " \t\r", &save)) {
    arg[n++] = t;
  }
  const char* error = NULL;
  uint32_t v = 0;
  if (n == 0) {
    error = "empty command";
  } else if ((strcmp(arg[0], "get") == 0 || strcmp(arg[0], "brownout") == 0 ||
              strcmp(arg[0], "quit") == 0) &&
             n != 1) {
    snprintf(reply, cap, "error: %s takes no arguments\n", arg[0]);
    return;
  } else if (strcmp(arg[0], "get") == 0) {
    Get(s, now, reply, cap);
    return;
  } else if (strcmp(arg[0], "door") == 0) {
    if (n == 2 && strcmp(arg[1], "open") == 0) g_pins.door_open = true;
    else if (n == 2 && strcmp(arg[1], "closed") == 0) g_pins.door_open = false;
    else error = "door takes open or closed";
  } else if (strcmp(arg[0], "xsync") == 0) {
    error = Xsync(arg, n);
  } else if (strcmp(arg[0], "current") == 0) {
    if (n == 2 && ParseU32(arg[1], 65535u, &v)) g_pins.ma_per_lamp = (uint16_t)v;
    else error = "current takes MA_PER_LAMP (0-65535)";
  } else if (strcmp(arg[0], "stuck") == 0) {
    if (n == 2 && strcmp(arg[1], "none") == 0) {
      g_pins.stuck_mask = 0;
    } else if (n == 2 && ParseU32(arg[1], IMPASTO_LAMP_COUNT - 1u, &v)) {
      g_pins.stuck_mask |= (uint16_t)(1u << v);
    } else {
      error = "stuck takes a lamp 0-8, or none";
    }
  } else if (strcmp(arg[0], "reset") == 0) {
    /* A simulated MCU reset: all state but the persistent region lost, STARTING with the
     * given cause. */
    if (n == 1) v = IMPASTO_RESET_SOFTWARE;
    if (n > 2 || (n == 2 && !ParseU32(arg[1], 255u, &v))) error = "reset takes [CAUSE] (0-255)";
    else posix_sim_reset(s, (uint8_t)v, now);
  } else if (strcmp(arg[0], "brownout") == 0) {
    posix_sim_reset(s, IMPASTO_RESET_BROWNOUT, now);
  } else if (strcmp(arg[0], "hang") == 0) {
    if (n == 2 && ParseU32(arg[1], MAX_HANG_MS, &v)) {
      s->hung = true;
      s->hang_start_ticks = now;
      s->hang_us = v * 1000u;
    } else {
      error = "hang takes MS (0-600000)";
    }
  } else if (strcmp(arg[0], "link") == 0) {
    error = Link(arg, n);
  } else if (strcmp(arg[0], "seed") == 0) {
    if (n == 2 && ParseU32(arg[1], UINT32_MAX, &v)) posix_link_seed(v);
    else error = "seed takes N (0-4294967295)";
  } else if (strcmp(arg[0], "quit") == 0) {
    s->quit = true;
  } else {
    snprintf(reply, cap,
             "error: unknown control command '%.40s' (get, door, xsync, current, stuck, "
             "reset, brownout, hang, link, seed, quit)\n",
             arg[0]);
    return;
  }
  if (error != NULL) snprintf(reply, cap, "error: %s\n", error);
  else snprintf(reply, cap, "ok\n");
}
