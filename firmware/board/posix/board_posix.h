/* The simulated board's pins: what the core drives and what tests drive, in one place. */
#ifndef IMPASTO_FIRMWARE_BOARD_POSIX_H_
#define IMPASTO_FIRMWARE_BOARD_POSIX_H_

#include <stdbool.h>
#include <stdint.h>

typedef struct {
  uint16_t lamps;
  bool trigger;
  bool door_open;
  /* X-sync model: -1 never; otherwise the contact closes xsync_delay_us after the
   * trigger's rising edge and stays closed xsync_len_us (the shutter's open time; 200 ms by
   * default, long enough that a descheduled simulator still sees it). */
  int32_t xsync_delay_us;
  uint32_t xsync_len_us;
  uint32_t trigger_rise_ticks;
  bool trigger_seen;
  uint16_t ma_per_lamp;
  uint32_t lamp_writes; /* board_set_lamps calls, for the tests */
  uint32_t trigger_pulses;
  int link_fd; /* -1 when no host is connected */
  uint32_t tx_dropped;
} posix_pins;

extern posix_pins g_pins;

#endif /* IMPASTO_FIRMWARE_BOARD_POSIX_H_ */
