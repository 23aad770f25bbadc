/* The contract between the portable core and a board (Klipper's split: the core never
 * touches a register; each board folder implements these few functions).  All are called
 * from the main loop only, never from an interrupt; a board may fill the X-sync edge queue
 * from an interrupt of its own. */
#ifndef IMPASTO_FIRMWARE_BOARD_H_
#define IMPASTO_FIRMWARE_BOARD_H_

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Free-running microsecond clock (IMPASTO_TICK_HZ); wraps every 2^32 us (71.6 min), so the
 * core only ever uses differences. */
uint32_t board_now_ticks(void);
/* Bit i drives lamp i (i < IMPASTO_LAMP_COUNT); other bits are ignored. */
void board_set_lamps(uint16_t mask);
void board_set_trigger(bool active);
/* Master lamp power.  The core calls this on every pass of its poll.  While `enable` is true
 * the board toggles its lamp-power pin once per call; false holds the pin low.  The pin
 * feeds a retriggerable monostable (firmware/README.md, "Lamp power"), so the lamps' supply
 * stays on only while the core keeps polling: a hung MCU, a stopped clock or a pin stuck at
 * either level all drop it within the monostable's period. */
void board_lamp_power(bool enable);
/* Camera X-sync (the flash contact closes when the shutter is fully open and releases when
 * it closes).  Current level, and the queue of edges the board timestamped in the tick
 * clock as they happened (on silicon by an EXTI interrupt; never by polling the level, so a
 * slow main loop still gets exact edge times).  pop returns false when no edge is queued. */
typedef struct {
  uint32_t ticks;
  bool closed; /* true: the contact closed (shutter open); false: it released */
} board_edge;
bool board_xsync_active(void);
bool board_xsync_pop_edge(board_edge* out);
/* Door interlock; true when open *or* when the switch wire is broken (fail safe). */
bool board_door_open(void);
/* Summed lamp supply current from the ADC, read fresh on every call (the core calls it on
 * every poll: this is the stuck-lamp detector's input). */
uint16_t board_lamp_current_ma(void);
/* Queues bytes for the host; returns false when the TX queue has no room (nothing queued:
 * a frame is queued whole or not at all). */
bool board_link_write(const uint8_t* data, size_t len);
/* Memory that survives a reset but not necessarily a power cut (BKPSRAM on the F405, a
 * static buffer in the simulator), at least `bytes` long and 4-byte aligned; NULL if the
 * board has none.  Its contents are arbitrary at first power-up: the core validates them
 * with its own checksum. */
void* board_persist_region(size_t bytes);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_FIRMWARE_BOARD_H_ */
