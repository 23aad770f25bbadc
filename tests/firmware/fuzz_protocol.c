/* libFuzzer target: the frame decoder, every message decoder, and the firmware core fed
 * arbitrary bytes with time, X-sync and the door also driven by the input.  Beyond "no
 * crash, no sanitizer report", it traps when a safety invariant breaks:
 *   - a lamp is lit while the core is shut down, disarmed or the door is open;
 *   - a lamp stays lit past its maximum on-time by more than one poll step. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "firmware/core/board.h"
#include "firmware/core/core.h"
#include "protocol/frame.h"
#include "protocol/messages.h"

static uint32_t g_now;
static uint16_t g_lamps;
static bool g_xsync;
static bool g_door;

uint32_t board_now_ticks(void) { return g_now; }
void board_set_lamps(uint16_t mask) { g_lamps = mask; }
void board_set_trigger(bool active) { (void)active; }
bool board_xsync_active(void) { return g_xsync; }
bool board_door_open(void) { return g_door; }
uint16_t board_lamp_current_ma(void) { return 6250; }
bool board_link_write(const uint8_t* data, size_t len) {
  (void)data;
  return len <= IMPASTO_MAX_ENCODED;
}

#define MAX_STEP_US 10000u /* the largest time step the harness takes per poll */

static void Check(const fw_core* c) {
  if (g_lamps != 0 && (c->shutdown || !c->armed || g_door)) __builtin_trap();
  if (g_lamps != c->lamp_mask) __builtin_trap();
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    if ((g_lamps & (1u << i)) &&
        g_now - c->on_since_ticks[i] > fw_max_on_ms(i) * 1000u + MAX_STEP_US) {
      __builtin_trap();
    }
  }
}

static void Feed(fw_core* c, uint8_t seq, uint8_t id, const uint8_t* p, size_t n) {
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t len = impasto_frame_encode(seq, id, p, n, buf, sizeof buf);
  fw_core_rx(c, buf, (uint32_t)len, g_now);
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  /* 1. Every message decoder on the raw input as a payload. */
#define FUZZ_DECODE(NAME, name, id, dir, FIELDS) \
  {                                              \
    impasto_msg_##name m;                        \
    (void)impasto_decode_##name(data, size, &m); \
  }
  IMPASTO_MESSAGES(FUZZ_DECODE)
#undef FUZZ_DECODE
  /* 2. The core, identified and armed, then the input byte by byte.  Bytes 0xF0-0xF3 are
   * harness controls (time, door, X-sync) and are not sent to the link. */
  static fw_core core;
  g_now = 1000;
  g_lamps = 0;
  g_xsync = false;
  g_door = false;
  fw_core_init(&core, IMPASTO_BOARD_POSIX, IMPASTO_RESET_POWER_ON, g_now);
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_identify id = {IMPASTO_PROTOCOL_VERSION, impasto_schema_hash(), 0};
  Feed(&core, 1, IMPASTO_MSG_IDENTIFY, p, impasto_encode_identify(&id, p, sizeof p));
  impasto_msg_heartbeat hb = {0, 0};
  Feed(&core, 2, IMPASTO_MSG_HEARTBEAT, p, impasto_encode_heartbeat(&hb, p, sizeof p));
  for (size_t i = 0; i < size; ++i) {
    uint8_t b = data[i];
    if (b == 0xF0 && i + 1 < size) {
      g_now += (uint32_t)data[++i] * (MAX_STEP_US / 256u);
    } else if (b == 0xF1) {
      g_door = !g_door;
    } else if (b == 0xF2) {
      g_xsync = !g_xsync;
    } else if (b == 0xF3) {
      /* a long quiet spell in 10 ms polls: exercises heartbeat loss and on-time limits */
      for (int k = 0; k < 300; ++k) {
        g_now += MAX_STEP_US;
        fw_core_poll(&core, g_now);
        Check(&core);
      }
    } else {
      fw_core_rx(&core, &b, 1, g_now);
    }
    fw_core_poll(&core, g_now);
    Check(&core);
  }
  return 0;
}
