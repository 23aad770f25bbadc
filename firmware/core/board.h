/* The contract between the portable core and a board (Klipper's split: the core never
 * touches a register; each board folder implements these few functions).  All are called
 * from the main loop only, never from an interrupt. */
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
/* Camera X-sync (flash contact closes when the shutter is fully open). */
bool board_xsync_active(void);
/* Door interlock; true when open *or* when the switch wire is broken (fail safe). */
bool board_door_open(void);
/* Summed lamp supply current from the ADC. */
uint16_t board_lamp_current_ma(void);
/* Queues bytes for the host; returns false when the TX queue has no room (nothing queued). */
bool board_link_write(const uint8_t* data, size_t len);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_FIRMWARE_BOARD_H_ */
