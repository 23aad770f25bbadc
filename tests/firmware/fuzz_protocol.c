/* libFuzzer target: every message decoder, the frame decoder, and the firmware core fed
 * arbitrary input through a fake board whose clock, door, X-sync and lamp current the input
 * also drives.  Beyond "no crash, no sanitizer report", it traps when a safety invariant
 * breaks (Check below):
 *   - a lamp is lit while the core is shut down, not armed, has no session, or the door is
 *     open;
 *   - a lamp stays lit longer than its max_on_ms plus one harness time step (measured by
 *     the fake board from the moment it switched the lamp on);
 *   - lamp power (fw_core_lamp_power, and the board pin) or the trigger is on while shut
 *     down;
 *   - the board's lamps differ from what the core believes it drives;
 *   - commands run more than once: the trigger rises more often than the steps of every
 *     distinct RUN_SEQUENCE (one per session and seq) the core was sent, and the core sends
 *     more replies than it received command frames.
 *
 * Input bytes, one at a time (protocol v2 runs only the command with the session's next
 * seq, so most ops build well-formed frames the core can act on):
 *   F0 t        time passes: t * 39 us (at most MAX_STEP_US), then a poll
 *   F1          the door toggles          F2   X-sync toggles (a timestamped edge)
 *   F3          3 s in 10 ms polls (heartbeat loss, on-time limits, dose window)
 *   F4 id n p.. a frame with the session's next seq, msg id `id`, n % 65 payload bytes
 *   F5 d id n p.. the same at next seq + (int8)d: retransmits, stale and ahead frames
 *   F6 c        a lamp current fault: c * 64 mA on top of the lit lamps' nominal draw
 *   F7 r        a reset: fw_core_init with cause r % 7 (the dose store survives)
 *   F8          a session: IDENTIFY (this build's version and hash) then HEARTBEAT
 *   other       a raw byte to the link
 * A session is opened first so that the first command frame in the input (the golden
 * vectors are the seeds) carries the next expected seq. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "firmware/core/board.h"
#include "firmware/core/core.h"
#include "protocol/frame.h"
#include "protocol/messages.h"

#define MAX_STEP_US 10000u /* the largest time step the harness takes between polls */

/* Names the broken invariant before the trap, so a crash report says which. */
#define FUZZ_ASSERT(cond)                                           \
  do {                                                              \
    if (!(cond)) {                                                  \
      fprintf(stderr, "fuzz_protocol: invariant failed: %s\n", #cond); \
      __builtin_trap();                                             \
    }                                                               \
  } while (0)
#define XSYNC_QUEUE 8u

/* ---- The fake board. ---- */

static uint32_t g_now;
static uint16_t g_lamps;
static uint32_t g_on_since[IMPASTO_LAMP_COUNT]; /* when the board switched each lamp on */
static bool g_trigger;
static uint32_t g_trigger_rises;
static bool g_lamp_power;
static bool g_xsync;
static board_edge g_edges[XSYNC_QUEUE];
static uint32_t g_edge_count;
static bool g_door;
static uint32_t g_fault_ma;
static _Alignas(8) uint8_t g_persist[2 * FW_DOSE_PERSIST_BYTES];
static impasto_deframer g_tx_deframer; /* what the core sends */
static uint32_t g_replies;             /* frames it sent with seq != 0 */

uint32_t board_now_ticks(void) { return g_now; }
void board_set_lamps(uint16_t mask) {
  mask &= (uint16_t)((1u << IMPASTO_LAMP_COUNT) - 1u);
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    uint16_t bit = (uint16_t)(1u << i);
    if ((mask & bit) && !(g_lamps & bit)) g_on_since[i] = g_now;
  }
  g_lamps = mask;
}
void board_set_trigger(bool active) {
  if (active && !g_trigger) g_trigger_rises++;
  g_trigger = active;
}
void board_lamp_power(bool enable) { g_lamp_power = enable; }
bool board_xsync_active(void) { return g_xsync; }
bool board_xsync_pop_edge(board_edge* out) {
  if (g_edge_count == 0) return false;
  *out = g_edges[0];
  memmove(g_edges, g_edges + 1, (g_edge_count - 1u) * sizeof g_edges[0]);
  g_edge_count--;
  return true;
}
bool board_door_open(void) { return g_door; }
uint16_t board_lamp_current_ma(void) {
  uint32_t lit = 0;
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) lit += (g_lamps >> i) & 1u;
  uint32_t ma = lit * FW_LAMP_NOMINAL_MA + g_fault_ma;
  return (uint16_t)(ma > 0xFFFFu ? 0xFFFFu : ma);
}
bool board_link_write(const uint8_t* data, size_t len) {
  impasto_frame f;
  for (size_t i = 0; i < len; ++i) {
    if (impasto_deframer_push(&g_tx_deframer, data[i], &f) == IMPASTO_DEFRAME_OK &&
        f.seq != 0) {
      g_replies++;
    }
  }
  return len <= IMPASTO_MAX_ENCODED;
}
void* board_persist_region(size_t bytes) { return bytes <= sizeof g_persist ? g_persist : NULL; }

/* ---- What the harness sent, deframed as the core deframes it. ---- */

#define MAX_RUNS 512u
static impasto_deframer g_rx_deframer;
static uint32_t g_commands;      /* frames sent with seq != 0 */
static uint32_t g_session_gen;   /* +1 at every IDENTIFY frame: a possible new session */
static uint32_t g_steps_allowed; /* steps of every distinct RUN_SEQUENCE */
static struct {
  uint32_t gen;
  uint16_t seq;
} g_runs[MAX_RUNS];
static uint32_t g_run_count;

static void Observe(const impasto_frame* f) {
  if (f->seq == 0) return;
  g_commands++;
  if (f->msg_id == IMPASTO_MSG_IDENTIFY) g_session_gen++;
  if (f->msg_id != IMPASTO_MSG_RUN_SEQUENCE || f->payload_len != 1) return;
  /* Within one session a seq runs at most once (no input is long enough to wrap 65535). */
  for (uint32_t k = 0; k < g_run_count; ++k) {
    if (g_runs[k].gen == g_session_gen && g_runs[k].seq == f->seq) return;
  }
  FUZZ_ASSERT(g_run_count < MAX_RUNS); /* a harness limit: -max_len keeps far below it */
  g_runs[g_run_count].gen = g_session_gen;
  g_runs[g_run_count].seq = f->seq;
  g_run_count++;
  g_steps_allowed += f->payload[0];
}

static fw_core g_core;

static void Link(const uint8_t* data, size_t len) {
  impasto_frame f;
  for (size_t i = 0; i < len; ++i) {
    if (impasto_deframer_push(&g_rx_deframer, data[i], &f) == IMPASTO_DEFRAME_OK) Observe(&f);
  }
  fw_core_rx(&g_core, data, (uint32_t)len, g_now);
}

static void Feed(uint16_t seq, uint8_t id, const uint8_t* p, size_t n) {
  uint8_t buf[IMPASTO_MAX_ENCODED];
  size_t len = impasto_frame_encode(seq, id, p, n, buf, sizeof buf);
  Link(buf, len);
}

/* seq + d in the 1..65535 cycle. */
static uint16_t SeqAdd(uint16_t seq, int32_t d) {
  int32_t s = ((int32_t)seq - 1 + d) % 65535;
  if (s < 0) s += 65535;
  return (uint16_t)(s + 1);
}

static void StartSession(uint16_t seq, uint32_t nonce) {
  uint8_t p[IMPASTO_MAX_PAYLOAD];
  impasto_msg_identify id = {IMPASTO_PROTOCOL_VERSION, impasto_schema_hash(), nonce, 0};
  Feed(seq, IMPASTO_MSG_IDENTIFY, p, impasto_encode_identify(&id, p, sizeof p));
  impasto_msg_heartbeat hb = {g_now / 1000u, 0};
  Feed(impasto_next_seq(seq), IMPASTO_MSG_HEARTBEAT, p,
       impasto_encode_heartbeat(&hb, p, sizeof p));
}

/* The first command frame in the raw input, if any: the session is started just before
 * its seq, so a golden vector used as a seed runs. */
static uint16_t FirstCommandSeq(const uint8_t* data, size_t size) {
  impasto_deframer d;
  impasto_deframer_init(&d);
  impasto_frame f;
  for (size_t i = 0; i < size; ++i) {
    if (impasto_deframer_push(&d, data[i], &f) == IMPASTO_DEFRAME_OK && f.seq != 0 &&
        f.msg_id != IMPASTO_MSG_IDENTIFY) {
      return f.seq;
    }
  }
  return 3;
}

static void Check(const fw_core* c) {
  FUZZ_ASSERT(g_lamps == 0 || (!c->shutdown && c->armed && c->session && !g_door));
  FUZZ_ASSERT(g_lamps == c->lamp_mask);
  FUZZ_ASSERT(!c->shutdown || (!fw_core_lamp_power(c) && !g_lamp_power && !g_trigger));
  for (uint8_t i = 0; i < IMPASTO_LAMP_COUNT; ++i) {
    FUZZ_ASSERT(!(g_lamps & (1u << i)) ||
                g_now - g_on_since[i] <= c->dose.s.lamp[i].max_on_ms * 1000u + MAX_STEP_US);
  }
  FUZZ_ASSERT(g_trigger_rises <= g_steps_allowed);
  FUZZ_ASSERT(g_replies <= g_commands);
}

static void Poll(void) {
  fw_core_poll(&g_core, g_now);
  Check(&g_core);
}

static void Reset(void) {
  /* 2 s before the 32-bit tick wrap: every time difference must survive it. */
  g_now = 0xFFFFFFFFu - 2000000u;
  g_lamps = 0;
  memset(g_on_since, 0, sizeof g_on_since);
  g_trigger = false;
  g_trigger_rises = 0;
  g_lamp_power = false;
  g_xsync = false;
  g_edge_count = 0;
  g_door = false;
  g_fault_ma = 0;
  memset(g_persist, 0, sizeof g_persist); /* first power-up */
  impasto_deframer_init(&g_tx_deframer);
  g_replies = 0;
  impasto_deframer_init(&g_rx_deframer);
  g_commands = 0;
  g_session_gen = 0;
  g_steps_allowed = 0;
  g_run_count = 0;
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

  /* 2. The core, identified and armed, then the input op by op. */
  Reset();
  fw_core_init(&g_core, IMPASTO_BOARD_POSIX, IMPASTO_RESET_POWER_ON, g_now);
  uint32_t nonce = 1;
  StartSession(SeqAdd(FirstCommandSeq(data, size), -2), nonce++);
  Poll();
  size_t i = 0;
  while (i < size) {
    uint8_t b = data[i++];
    switch (b) {
      case 0xF0:
        if (i < size) g_now += (uint32_t)data[i++] * (MAX_STEP_US / 256u);
        break;
      case 0xF1:
        g_door = !g_door;
        break;
      case 0xF2:
        g_xsync = !g_xsync;
        if (g_edge_count < XSYNC_QUEUE) {
          g_edges[g_edge_count].ticks = g_now;
          g_edges[g_edge_count].closed = g_xsync;
          g_edge_count++;
        }
        break;
      case 0xF3:
        for (int k = 0; k < 300; ++k) {
          g_now += MAX_STEP_US;
          Poll();
        }
        break;
      case 0xF4:
      case 0xF5: {
        int32_t delta = 0;
        if (b == 0xF5 && i < size) delta = (int8_t)data[i++];
        if (i + 2 > size) break;
        uint8_t id = data[i++];
        size_t n = data[i++] % (IMPASTO_MAX_PAYLOAD + 1u);
        if (n > size - i) n = size - i;
        Feed(SeqAdd(g_core.expected_seq, delta), id, data + i, n);
        i += n;
        break;
      }
      case 0xF6:
        if (i < size) g_fault_ma = (uint32_t)data[i++] * 64u;
        break;
      case 0xF7: {
        uint8_t cause = i < size ? (uint8_t)(data[i++] % 7u) : IMPASTO_RESET_POWER_ON;
        fw_core_init(&g_core, IMPASTO_BOARD_POSIX, cause, g_now);
        impasto_deframer_init(&g_rx_deframer); /* as the core's own, or the two drift */
        FUZZ_ASSERT(g_lamps == 0 && !g_trigger && !g_lamp_power); /* dark at once */
        break;
      }
      case 0xF8:
        StartSession(g_core.expected_seq, nonce++);
        break;
      default:
        Link(&b, 1);
        break;
    }
    Poll();
  }
  return 0;
}
