/* Reset and power: the brown-out reset level, the reset cause, and the backup SRAM that
 * keeps the light dose across resets (firmware/README.md, "Power-up and reset"). */
#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"
#include "firmware/core/board.h"
#include "protocol/messages.h"

/* An option byte change erases and rewrites the user configuration sector (RM0090 §3.7.2),
 * of the order of a 16 KiB sector erase (DS8626 tERASE16KB, hundreds of ms): 2 s bounds it
 * with margin.  The CPU may stall on its next flash fetch until it is done. */
#define FLASH_OPT_TIMEOUT_US 2000000u

static bool WaitFlashIdle(void) {
  uint32_t t0 = board_now_ticks();
  for (uint32_t guard = 0; guard < 100000000u; ++guard) {
    if ((FLASH_SR & FLASH_SR_BSY) == 0) return true;
    if (board_now_ticks() - t0 > FLASH_OPT_TIMEOUT_US) return false;
  }
  return false;
}

/* The BOR holds the chip in reset while VDD is under the threshold, so the lamps' MOSFET
 * gates are never driven by a CPU running out of its voltage range (the reset default,
 * BOR off, leaves only the POR/PDR at ~1.8 V).  Level 3 (2.70-3.60 V) is the highest: the
 * board runs at 3.3 V.  The option bytes keep it, so this writes once in a chip's life;
 * every later boot finds level 3 and returns at the first read. */
void stm32_bor_init(void) {
  if ((FLASH_OPTCR & FLASH_OPTCR_BOR_LEV_MASK) == FLASH_OPTCR_BOR_LEV_3) return;
  if (!WaitFlashIdle()) return;
  /* Keys only if locked: a key sequence out of place is a wrong sequence, which returns a
   * bus error (a fault here) and keeps OPTCR locked until the next reset (§3.7.2). */
  if (FLASH_OPTCR & FLASH_OPTCR_OPTLOCK) {
    FLASH_OPTKEYR = FLASH_OPTKEY1;
    FLASH_OPTKEYR = FLASH_OPTKEY2;
    if (FLASH_OPTCR & FLASH_OPTCR_OPTLOCK) return;
  }
  /* Every other option (read protection, write protection, watchdog mode) as it is. */
  uint32_t optcr = FLASH_OPTCR & ~(FLASH_OPTCR_BOR_LEV_MASK | FLASH_OPTCR_OPTSTRT);
  FLASH_OPTCR = optcr | FLASH_OPTCR_BOR_LEV_3;
  FLASH_OPTCR = optcr | FLASH_OPTCR_BOR_LEV_3 | FLASH_OPTCR_OPTSTRT;
  (void)WaitFlashIdle(); /* on a timeout the old level stands and the next boot tries again */
  FLASH_SR = FLASH_SR_ERRORS;
  FLASH_OPTCR |= FLASH_OPTCR_OPTLOCK;
}

/* RCC_CSR (RM0090 §7.3.21): a power-on sets PORRSTF and BORRSTF (and PINRSTF: every
 * reset source pulls NRST); a brown-out sets BORRSTF alone; the watchdogs, software and
 * low-power resets set their own flag (and PINRSTF).  The flags accumulate until RMVF. */
uint8_t stm32_reset_cause(void) {
  uint32_t csr = RCC_CSR;
  RCC_CSR |= RCC_CSR_RMVF;
  if (csr & (RCC_CSR_IWDGRSTF | RCC_CSR_WWDGRSTF)) return IMPASTO_RESET_WATCHDOG;
  if (csr & RCC_CSR_LPWRRSTF) return IMPASTO_RESET_LOW_POWER;
  if (csr & RCC_CSR_SFTRSTF) return IMPASTO_RESET_SOFTWARE;
  if (csr & RCC_CSR_PORRSTF) return IMPASTO_RESET_POWER_ON;
  if (csr & RCC_CSR_BORRSTF) return IMPASTO_RESET_BROWNOUT;
  if (csr & RCC_CSR_PINRSTF) return IMPASTO_RESET_PIN;
  return IMPASTO_RESET_UNKNOWN;
}

/* The backup SRAM (RM0090 §5.1.2, "Backup SRAM"): PWR clock on, backup domain write
 * protection off (PWR_CR DBP), BKPSRAM clock on.  Then one word is checked to hold what is
 * written (and put back as it was): a backup domain that stayed write-protected, or memory
 * that reads 0 and ignores writes, is no persistent memory, and the core is told so by
 * NULL rather than left to find its checksum failing on every boot.  Under QEMU 7.2 this is
 * what happens: its BKPSRAM is an unimplemented-device stub of only 1 KiB, and a dose store
 * larger than that would bus-fault beyond 0x40024400. */
void* board_persist_region(size_t bytes) {
  if (bytes > BKPSRAM_BYTES) return NULL;
  RCC_APB1ENR |= RCC_APB1ENR_PWREN;
  (void)RCC_APB1ENR;
  PWR_CR |= PWR_CR_DBP;
  (void)PWR_CR;
  RCC_AHB1ENR |= RCC_AHB1ENR_BKPSRAMEN;
  (void)RCC_AHB1ENR; /* ES0182, "Delay after an RCC peripheral clock enabling" */
  /* A reset between the two writes leaves that word inverted: it is the first copy's, and
   * the core's two checksummed copies survive the loss of one. */
  volatile uint32_t* first = (volatile uint32_t*)BKPSRAM_BASE;
  uint32_t kept = *first;
  *first = ~kept;
  bool holds = *first == ~kept;
  *first = kept;
  return holds ? (void*)BKPSRAM_BASE : NULL;
}
