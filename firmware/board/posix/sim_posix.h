/* The simulator around the core: simulated resets, a hung MCU with its watchdog, and the
 * control socket's commands (main_posix.c's usage comment lists them). */
#ifndef IMPASTO_FIRMWARE_SIM_POSIX_H_
#define IMPASTO_FIRMWARE_SIM_POSIX_H_

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "firmware/core/core.h"

typedef struct {
  fw_core* core;
  /* `hang MS`: neither polled nor fed bytes since hang_start_ticks. */
  bool hung;
  uint32_t hang_start_ticks;
  uint32_t hang_us;
  bool quit; /* `quit` was asked */
} posix_sim;

/* An MCU reset: the pins go to their reset level (the relay drops, lamps go dark), the
 * persistent region is kept, and the core starts again with `cause` at `now`. */
void posix_sim_reset(posix_sim* s, uint8_t cause, uint32_t now);
/* Ends a hang when its time is up: polling resumes, or, past the watchdog period, the
 * watchdog resets the MCU POSIX_WATCHDOG_US after the hang began. */
void posix_sim_step(posix_sim* s, uint32_t now);
/* Runs one control command (`line` without its newline) and writes the one-line answer,
 * newline included, to `reply`. */
void posix_control(posix_sim* s, char* line, uint32_t now, char* reply, size_t cap);

#endif /* IMPASTO_FIRMWARE_SIM_POSIX_H_ */
