/* board.h for a Linux process: pins are fields of g_pins, the clock is CLOCK_MONOTONIC. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "firmware/board/posix/board_posix.h"
#include "firmware/core/board.h"
#include "protocol/messages.h"

posix_pins g_pins = {
    .xsync_delay_us = 2000, .xsync_len_us = 200000, .ma_per_lamp = 6250, .link_fd = -1};

uint32_t board_now_ticks(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  uint64_t us = (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
  return (uint32_t)us; /* wraps like the MCU's 32-bit counter */
}

void board_set_lamps(uint16_t mask) {
  g_pins.lamps = (uint16_t)(mask & ((1u << IMPASTO_LAMP_COUNT) - 1u));
  g_pins.lamp_writes++;
}

void board_set_trigger(bool active) {
  if (active && !g_pins.trigger) {
    g_pins.trigger_rise_ticks = board_now_ticks();
    g_pins.trigger_seen = true;
    g_pins.trigger_pulses++;
  }
  g_pins.trigger = active;
}

bool board_xsync_active(void) {
  if (g_pins.xsync_delay_us < 0 || !g_pins.trigger_seen) return false;
  uint32_t since = board_now_ticks() - g_pins.trigger_rise_ticks;
  return since >= (uint32_t)g_pins.xsync_delay_us &&
         since < (uint32_t)g_pins.xsync_delay_us + g_pins.xsync_len_us;
}

bool board_door_open(void) { return g_pins.door_open; }

uint16_t board_lamp_current_ma(void) {
  uint32_t lit = 0;
  for (uint16_t m = g_pins.lamps; m != 0; m &= (uint16_t)(m - 1u)) lit++;
  uint32_t ma = lit * g_pins.ma_per_lamp;
  return (uint16_t)(ma > 0xFFFFu ? 0xFFFFu : ma);
}

bool board_link_write(const uint8_t* data, size_t len) {
  if (g_pins.link_fd < 0) return false;
  size_t off = 0;
  while (off < len) {
    ssize_t n = send(g_pins.link_fd, data + off, len - off, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      /* The host stopped reading: drop rather than stall the core (as the MCU's full TX
       * ring does).  A frame cut short here is a bad frame to the host, which resyncs. */
      g_pins.tx_dropped++;
      return false;
    }
    if (n < 0) {
      /* Non-socket fds (a pty) cannot take send(); fall back to write(). */
      if (errno == ENOTSOCK) n = write(g_pins.link_fd, data + off, len - off);
      if (n < 0) {
        g_pins.tx_dropped++;
        return false;
      }
    }
    off += (size_t)n;
  }
  return true;
}
