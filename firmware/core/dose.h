/* Light dose bookkeeping: every lamp's total on-time, its on-time over a rolling window with
 * a budget, its per-switch-on limit and its minimum off-time.  The state lives in memory
 * that survives a reset (board_persist_region), as two checksummed copies written in turn,
 * so a reset at any instruction leaves at least one whole copy: counters are never lost to
 * a crash and never restart at zero after a watchdog or brown-out reset.
 *
 * Rolling window: FW_DOSE_BUCKETS buckets of FW_DOSE_BUCKET_S seconds; the window's on-time
 * is the sum of every bucket, so it covers between (BUCKETS-1) and BUCKETS bucket lengths
 * of history.  Time spent in reset is unknown and counted as zero: after a reset the
 * window only forgets more slowly (the conservative direction). */
#ifndef IMPASTO_FIRMWARE_DOSE_H_
#define IMPASTO_FIRMWARE_DOSE_H_

#include <stdbool.h>
#include <stdint.h>

#include "protocol/messages.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Compiled ceilings: the host may lower each limit (SET_DOSE_LIMIT), never raise it past
 * these.  600 s of light per lamp per rolling hour (a 1/6 duty cycle) is ~40 nine-lamp
 * captures at the booth's 1.5 s per frame, far above a night's queue per hour, and stops a
 * host that keeps a lamp lit (the 19.8 s on / 0.1 s off abuse ran at 99 % duty) within
 * about 10 minutes.  The 200 ms minimum off-time stops a host from flickering a lamp
 * (each switch-on of a halogen filament is an inrush of several times its current) and from
 * splitting one long exposure into many just under the per-switch-on limit. */
#define FW_DOSE_WINDOW_S 3600u
#define FW_DOSE_BUCKETS 20u
#define FW_DOSE_BUCKET_S (FW_DOSE_WINDOW_S / FW_DOSE_BUCKETS)
#define FW_DOSE_WINDOW_CEILING_MS 600000u
#define FW_MAX_ON_CEILING_MS IMPASTO_MAX_ON_MS
#define FW_MIN_OFF_FLOOR_MS 200u
#define FW_MIN_OFF_MAX_MS 60000u /* a longer rest than a minute is a typo, refused */

typedef struct {
  uint32_t total_ms;                     /* since the store was first created */
  uint32_t rem_us;                       /* sub-millisecond remainder of total_ms */
  uint32_t bucket_ms[FW_DOSE_BUCKETS];   /* on-time per window bucket */
  uint32_t window_limit_ms;              /* <= FW_DOSE_WINDOW_CEILING_MS */
  uint32_t max_on_ms;                    /* <= FW_MAX_ON_CEILING_MS */
  uint32_t min_off_ms;                   /* >= FW_MIN_OFF_FLOOR_MS */
} fw_lamp_dose;

typedef struct {
  uint32_t magic;
  uint32_t generation; /* the newer valid copy wins at load */
  uint32_t bucket;     /* index of the current bucket */
  uint32_t bucket_elapsed_us;
  fw_lamp_dose lamp[IMPASTO_LAMP_COUNT];
  uint32_t checksum; /* FNV-1a over every byte before it */
} fw_dose_state;

typedef struct {
  fw_dose_state s;       /* the working copy */
  void* region;          /* two fw_dose_state copies in persistent memory, or NULL */
  bool restored;         /* s came from the persistent region at init */
  bool dirty;            /* s changed since the last store */
  /* Not persisted: when each lamp last went on and off, in ticks (the MCU clock restarts
   * at reset, and a reset switches every lamp off). */
  uint32_t on_since_ticks[IMPASTO_LAMP_COUNT];
  uint32_t off_since_ticks[IMPASTO_LAMP_COUNT];
  bool ever_off[IMPASTO_LAMP_COUNT]; /* false until the first switch-off since init */
} fw_dose;

/* Bytes of persistent memory the dose store needs (two copies). */
#define FW_DOSE_PERSIST_BYTES (2u * sizeof(fw_dose_state))

/* Loads the newer valid copy from `region` (may be NULL), else starts from zero with the
 * compiled limits.  `now` starts every lamp's off-time (a reset counts as a switch-off). */
void fw_dose_init(fw_dose* d, void* region, uint32_t now);
/* Charges `dt_us` of on-time to each lamp in `lit_mask` and advances the window. */
void fw_dose_advance(fw_dose* d, uint16_t lit_mask, uint32_t dt_us);
/* Writes the working copy to the older persistent slot if it changed. */
void fw_dose_store(fw_dose* d);
/* On-time of `lamp` in the rolling window, ms. */
uint32_t fw_dose_window_ms(const fw_dose* d, uint8_t lamp);
/* Remaining rolling budget of `lamp`, ms (0 when spent). */
uint32_t fw_dose_remaining_ms(const fw_dose* d, uint8_t lamp);
/* True when `lamp` has rested its minimum off-time by `now` (or has not been on since
 * init). */
bool fw_dose_rested(const fw_dose* d, uint8_t lamp, uint32_t now);
/* Records a switch-on / switch-off at `now`. */
void fw_dose_switched(fw_dose* d, uint16_t turned_on, uint16_t turned_off, uint32_t now);
/* Lowers (or restores up to the ceilings) one lamp's limits, or every lamp's with
 * IMPASTO_ALL_LAMPS.  Returns 0 or an impasto_nak_reason with *detail naming the lamp or the
 * field (1 window_limit_ms, 2 max_on_ms, 3 min_off_ms). */
uint8_t fw_dose_set_limits(fw_dose* d, const impasto_msg_set_dose_limit* m, uint8_t* detail);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_FIRMWARE_DOSE_H_ */
