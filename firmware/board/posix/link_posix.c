/* The wire between the host and the simulated MCU: a socket (or pty) writer that never
 * puts a truncated frame on the wire, and frame-level fault injection in both directions
 * (`link drop|dup|reorder|corrupt RATE`, control socket).
 *
 * Faults act on whole frames, split at the 0x00 delimiter: from the host, bytes are
 * gathered until their delimiter before they reach fw_core_rx; towards the host,
 * board_link_write is always given one whole frame.  Every fault draws from one xorshift32
 * generator seeded by `seed N`, so a failing run repeats with the same seed and the same
 * traffic. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <unistd.h>

#include "firmware/board/posix/board_posix.h"
#include "firmware/core/board.h"
#include "protocol/frame.h"

/* Bytes of frames the socket has not accepted yet, as the F405's 1 KiB TX ring. */
#define TX_QUEUE_BYTES 1024u

typedef struct {
  uint8_t bytes[IMPASTO_MAX_ENCODED];
  size_t len;
  uint8_t copies; /* 0: nothing held; 2: a duplicated frame held back */
  uint32_t since_ticks;
} held_frame;

typedef struct {
  double rate[POSIX_FAULT_COUNT];
  uint32_t injected[POSIX_FAULT_COUNT];
  uint32_t prng;
  held_frame held_rx, held_tx;
  uint8_t rx_frame[IMPASTO_MAX_ENCODED]; /* the host's frame so far */
  size_t rx_len;
  bool rx_overflow; /* passing a too-long frame through untouched up to its delimiter */
  uint8_t tx_queue[TX_QUEUE_BYTES];
  size_t tx_len;
} link_state;

static link_state g_link;

typedef void (*emit_fn)(void* ctx, const uint8_t* data, size_t len, uint32_t now);

/* murmur3's finaliser: small seeds (1, 2, ...) would otherwise start xorshift32 on tiny
 * outputs, i.e. a fault on the very first frames whatever the rate. */
static uint32_t MixSeed(uint32_t x) {
  x ^= x >> 16;
  x *= 0x85EBCA6Bu;
  x ^= x >> 13;
  x *= 0xC2B2AE35u;
  x ^= x >> 16;
  return x != 0 ? x : 0x6D2B79F5u; /* xorshift32 is stuck at 0 */
}

static uint32_t NextRandom(void) {
  if (g_link.prng == 0) g_link.prng = MixSeed(1); /* the default seed */
  uint32_t x = g_link.prng;
  x ^= x << 13;
  x ^= x >> 17;
  x ^= x << 5;
  g_link.prng = x;
  return x;
}

static bool Chance(posix_fault f) {
  if (!(g_link.rate[f] > 0.0)) return false; /* no draw while a fault is off */
  return (double)NextRandom() < g_link.rate[f] * 4294967296.0;
}

void posix_link_set_rate(posix_fault f, double rate) { g_link.rate[f] = rate; }

void posix_link_faults_off(void) {
  for (int f = 0; f < POSIX_FAULT_COUNT; f++) g_link.rate[f] = 0.0;
}

void posix_link_seed(uint32_t seed) { g_link.prng = MixSeed(seed); }

uint32_t posix_link_injected(posix_fault f) { return g_link.injected[f]; }

const char* posix_fault_name(posix_fault f) {
  static const char* const kNames[POSIX_FAULT_COUNT] = {"drop", "dup", "reorder", "corrupt"};
  return f < POSIX_FAULT_COUNT ? kNames[f] : "?";
}

/* XORs one nonzero byte with a value that keeps it nonzero: a byte turned into 0x00 would
 * split the frame in two, and the fault would be two bad frames instead of one. */
static bool Corrupt(uint8_t* frame, size_t len) {
  size_t candidates = 0;
  for (size_t i = 0; i < len; i++) candidates += frame[i] != 0;
  if (candidates == 0) return false;
  size_t pick = NextRandom() % candidates;
  for (size_t i = 0; i < len; i++) {
    if (frame[i] == 0 || pick-- != 0) continue;
    uint8_t x;
    do {
      x = (uint8_t)(1u + NextRandom() % 255u);
    } while (x == frame[i]);
    frame[i] ^= x;
    return true;
  }
  return false;
}

static void ReleaseHeld(held_frame* h, emit_fn emit, void* ctx, uint32_t now) {
  for (uint8_t k = 0; k < h->copies; k++) emit(ctx, h->bytes, h->len, now);
  h->copies = 0;
}

/* One whole frame through the faults, in order: drop, corrupt, duplicate, reorder. */
static void PassFrame(held_frame* held, const uint8_t* frame, size_t len, emit_fn emit,
                      void* ctx, uint32_t now) {
  if (Chance(POSIX_FAULT_DROP)) {
    g_link.injected[POSIX_FAULT_DROP]++;
    return;
  }
  uint8_t buf[IMPASTO_MAX_ENCODED];
  memcpy(buf, frame, len);
  if (Chance(POSIX_FAULT_CORRUPT) && Corrupt(buf, len)) g_link.injected[POSIX_FAULT_CORRUPT]++;
  uint8_t copies = 1;
  if (Chance(POSIX_FAULT_DUP)) {
    copies = 2;
    g_link.injected[POSIX_FAULT_DUP]++;
  }
  if (held->copies == 0 && Chance(POSIX_FAULT_REORDER)) {
    memcpy(held->bytes, buf, len);
    held->len = len;
    held->copies = copies;
    held->since_ticks = now;
    g_link.injected[POSIX_FAULT_REORDER]++;
    return;
  }
  for (uint8_t k = 0; k < copies; k++) emit(ctx, buf, len, now);
  ReleaseHeld(held, emit, ctx, now); /* this was the frame a held one waited for */
}

/* ---- Towards the host. ---- */

/* Bytes the fd took now (0: it would block), or -1 when the connection is gone. */
static ssize_t SendSome(const uint8_t* data, size_t len) {
  for (;;) {
    ssize_t n = send(g_pins.link_fd, data, len, MSG_NOSIGNAL);
    if (n < 0 && errno == ENOTSOCK) n = write(g_pins.link_fd, data, len); /* a pty */
    if (n >= 0) return n;
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return 0;
    return -1;
  }
}

static void TxFlush(void) {
  while (g_link.tx_len > 0 && g_pins.link_fd >= 0) {
    ssize_t n = SendSome(g_link.tx_queue, g_link.tx_len);
    if (n == 0) return;
    if (n < 0) {
      g_link.tx_len = 0; /* the host is gone; the main loop sees it on its next read */
      return;
    }
    g_link.tx_len -= (size_t)n;
    memmove(g_link.tx_queue, g_link.tx_queue + n, g_link.tx_len);
  }
}

static bool TxRoom(size_t len) {
  return g_link.tx_len == 0 || TX_QUEUE_BYTES - g_link.tx_len >= len;
}

/* A frame goes to the socket whole or, behind the queue, whole or not at all.  Why: the
 * host's deframer only resynchronises at a 0x00.  A frame cut short (send() took part of
 * it, the rest was dropped) leaves the host mid-frame, and the next frame's bytes join the
 * cut one into a single bad frame: two frames lost for one full socket, and the second is
 * as likely a SHUTDOWN event as anything.  Dropping only whole new frames costs exactly the
 * frames dropped, which the host sees as gaps in the event sequence numbers. */
static void TxEmit(void* ctx, const uint8_t* data, size_t len, uint32_t now) {
  (void)ctx;
  (void)now;
  if (g_pins.link_fd < 0) return;
  TxFlush();
  if (!TxRoom(len) || len > TX_QUEUE_BYTES) {
    g_pins.tx_dropped++;
    return;
  }
  size_t sent = 0;
  if (g_link.tx_len == 0) {
    ssize_t n = SendSome(data, len);
    if (n < 0) return; /* host gone */
    sent = (size_t)n;
  }
  memcpy(g_link.tx_queue + g_link.tx_len, data + sent, len - sent);
  g_link.tx_len += len - sent;
}

bool board_link_write(const uint8_t* data, size_t len) {
  if (g_pins.link_fd < 0) return false;
  TxFlush();
  if (!TxRoom(len) || len > TX_QUEUE_BYTES) {
    g_pins.tx_dropped++;
    return false; /* nothing queued: the core counts the frame as dropped */
  }
  if (len > sizeof g_link.held_tx.bytes) {
    TxEmit(NULL, data, len, 0); /* not a frame of ours: no faults, passed as it is */
  } else {
    PassFrame(&g_link.held_tx, data, len, TxEmit, NULL, board_now_ticks());
  }
  return true;
}

bool posix_link_tx_pending(void) { return g_link.tx_len > 0; }

/* ---- From the host. ---- */

void posix_link_rx(const uint8_t* data, size_t len, uint32_t now, posix_rx_sink sink,
                   void* ctx) {
  static const uint8_t kDelimiter = 0;
  for (size_t i = 0; i < len; i++) {
    uint8_t b = data[i];
    if (g_link.rx_overflow) {
      /* Longer than any frame: the core discards it whole; it sees it unchanged. */
      sink(ctx, &b, 1, now);
      g_link.rx_overflow = b != 0;
    } else if (b != 0 && g_link.rx_len + 1 >= sizeof g_link.rx_frame) {
      sink(ctx, g_link.rx_frame, g_link.rx_len, now);
      sink(ctx, &b, 1, now);
      g_link.rx_len = 0;
      g_link.rx_overflow = true;
    } else if (b != 0) {
      g_link.rx_frame[g_link.rx_len++] = b;
    } else if (g_link.rx_len == 0) {
      sink(ctx, &kDelimiter, 1, now); /* a lone delimiter (host resync) is not a frame */
    } else {
      g_link.rx_frame[g_link.rx_len++] = 0;
      PassFrame(&g_link.held_rx, g_link.rx_frame, g_link.rx_len, sink, ctx, now);
      g_link.rx_len = 0;
    }
  }
}

void posix_link_rx_discard(void) {
  /* Bounded: a host that floods faster than we read must not keep the sim here. */
  uint8_t buf[4096];
  for (int i = 0; i < 64 && g_pins.link_fd >= 0; i++) {
    ssize_t n = read(g_pins.link_fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break; /* empty (the fd is non-blocking), or EOF: the main loop sees it */
  }
  g_link.rx_len = 0;
  g_link.rx_overflow = false;
  g_link.held_rx.copies = 0;
}

void posix_link_attach(int fd) {
  g_pins.link_fd = fd;
  /* The rest of a frame begun on the old connection would be a truncated frame on the new
   * one; frames held for the old host are not the new host's business. */
  g_link.tx_len = 0;
  g_link.held_tx.copies = 0;
  g_link.rx_len = 0;
  g_link.rx_overflow = false;
  g_link.held_rx.copies = 0;
}

void posix_link_service(uint32_t now, bool rx_live, posix_rx_sink sink, void* ctx) {
  TxFlush();
  if (g_link.held_tx.copies > 0 && now - g_link.held_tx.since_ticks >= POSIX_REORDER_HOLD_US) {
    ReleaseHeld(&g_link.held_tx, TxEmit, NULL, now);
  }
  if (rx_live && g_link.held_rx.copies > 0 &&
      now - g_link.held_rx.since_ticks >= POSIX_REORDER_HOLD_US) {
    ReleaseHeld(&g_link.held_rx, sink, ctx, now);
  }
}
