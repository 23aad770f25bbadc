/* The simulated board: its pins (what the core drives and what tests drive, in one place),
 * the lamp-power relay, the persistent region and the link to the host with frame-level
 * fault injection.  board_posix.c implements board.h; link_posix.c the link. */
#ifndef IMPASTO_FIRMWARE_BOARD_POSIX_H_
#define IMPASTO_FIRMWARE_BOARD_POSIX_H_

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "firmware/core/board.h"

/* The lamp-power monostable's period: the relay holds while enable pulses (one per core
 * poll) come at least this often, and drops RELAY_HOLD_US after the last one. */
#define RELAY_HOLD_US 10000u
/* The STM32 board's IWDG period (firmware/README.md): a hang longer than this ends in a
 * watchdog reset. */
#define POSIX_WATCHDOG_US 500000u
/* Size of the memory that survives a reset (the F405 has 4 KiB of BKPSRAM). */
#define POSIX_PERSIST_BYTES 4096u

typedef enum {
  POSIX_XSYNC_NORMAL = 0, /* closes xsync_delay_us after the trigger edge, for xsync_len_us */
  POSIX_XSYNC_NEVER,      /* no flash contact (a camera that never fires) */
  POSIX_XSYNC_STUCK,      /* the contact is always closed (a shorted cable): no edges */
  POSIX_XSYNC_NORELEASE,  /* closes after the delay and never releases */
} posix_xsync_mode;

typedef struct {
  uint16_t lamps;      /* the commanded mask */
  uint16_t stuck_mask; /* lamps lit regardless of the mask (a shorted MOSFET) */
  bool trigger;
  bool door_open;
  /* X-sync model: after each trigger rising edge at T the contact closes at
   * T + xsync_delay_us and releases at T + xsync_delay_us + xsync_len_us (the shutter's open
   * time, 50 ms by default: the core keeps the lamp on until the release plus a margin, so
   * a longer default would slow every test). */
  posix_xsync_mode xsync_mode;
  uint32_t xsync_delay_us;
  uint32_t xsync_len_us;
  uint32_t trigger_rise_ticks;
  bool trigger_seen;
  /* What a camera on the trigger input saw at the last rising edge: the lamps physically
   * lit at that instant (`trig_lit=` in `get`), so a simulated triggered camera renders the
   * frame of the edge, not of the moment it asks. */
  uint16_t trigger_lit_mask;
  /* `xsync skip N`: the next N trigger edges produce no contact at all (a camera that
   * missed them), after which the mode above applies again. */
  uint32_t xsync_skip;
  bool trigger_missed; /* the current trigger edge is one of those skipped */
  uint8_t xsync_popped;     /* edges of the current trigger already popped */
  board_edge xsync_carry[4]; /* due but unpopped edges of earlier triggers, oldest first */
  uint8_t xsync_carry_len;
  /* Lamp-power relay: on while the last enable pulse is under RELAY_HOLD_US old. */
  bool relay_pulsed;
  uint32_t relay_pulse_ticks;
  uint32_t relay_pulses;
  uint16_t ma_per_lamp;
  uint32_t lamp_writes; /* board_set_lamps calls, for the tests */
  uint32_t trigger_pulses;
  int link_fd; /* -1 when no host is connected */
  uint32_t tx_dropped; /* whole frames the host's socket had no room for */
} posix_pins;

extern posix_pins g_pins;

/* Whether the master lamp power is on at `now` (a retriggerable monostable). */
bool posix_relay_on(uint32_t now);
/* The lamps physically lit at `now`: (commanded | stuck) while the relay is on. */
uint16_t posix_lit_mask(uint32_t now);
/* What an MCU reset does to the pins: outputs to their reset level (lamps off, trigger low,
 * power pin low so the relay drops), and the X-sync edges captured so far are lost.  The
 * persistent region, the stuck lamps, the door and the camera model are kept. */
void posix_board_reset(uint32_t now);
/* First power-up: the persistent region holds what `path` saved (when given and whole),
 * else arbitrary bytes, as SRAM does. */
void posix_persist_load(const char* path);
/* Saves the region to `path` when it changed since the last save (atomically: a crash
 * mid-save keeps the old file).  Returns false on an I/O error. */
bool posix_persist_save(const char* path);

/* link_posix.c: the wire between the host and the core.  Faults apply per frame (bytes up
 * to a 0x00 delimiter) in both directions. */
typedef enum {
  POSIX_FAULT_DROP = 0, /* not delivered */
  POSIX_FAULT_DUP,      /* delivered twice */
  POSIX_FAULT_REORDER,  /* delivered after the next frame (or after POSIX_REORDER_HOLD_US) */
  POSIX_FAULT_CORRUPT,  /* one byte XORed with a nonzero value (never into a delimiter) */
  POSIX_FAULT_COUNT,
} posix_fault;
#define POSIX_REORDER_HOLD_US 50000u

typedef void (*posix_rx_sink)(void* ctx, const uint8_t* data, size_t len, uint32_t now);

void posix_link_set_rate(posix_fault f, double rate); /* 0..1 */
void posix_link_faults_off(void);
void posix_link_seed(uint32_t seed);
uint32_t posix_link_injected(posix_fault f);
const char* posix_fault_name(posix_fault f);
/* A new host connection (or -1): bytes queued or held for the old one are forgotten. */
void posix_link_attach(int fd);
/* Bytes read from the host: complete frames go to `sink` with faults applied. */
void posix_link_rx(const uint8_t* data, size_t len, uint32_t now, posix_rx_sink sink,
                   void* ctx);
/* An MCU reset after a hang: what the host sent meanwhile (still in the kernel's socket
 * buffer: a hung core reads nothing) is lost, as the RX ring does not survive a reset, and
 * so are a partly received frame and one held for reordering. */
void posix_link_rx_discard(void);
/* Every main-loop pass: sends what the socket could not take before, and releases frames
 * held for reordering longer than POSIX_REORDER_HOLD_US (towards the core only when
 * `rx_live`: a hung core receives nothing). */
void posix_link_service(uint32_t now, bool rx_live, posix_rx_sink sink, void* ctx);
/* Bytes of a frame the socket has not taken yet: poll for POLLOUT. */
bool posix_link_tx_pending(void);

#endif /* IMPASTO_FIRMWARE_BOARD_POSIX_H_ */
