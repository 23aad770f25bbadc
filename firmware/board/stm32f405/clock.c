/* Clock tree.  Every wait for a ready flag is bounded: on real silicon a dead
 * crystal must not hang the lamp controller (it falls back to the 16 MHz HSI), and under
 * QEMU, whose RCC is an unimplemented stub reading 0, the same code must come through. */
#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"

/* HSE start-up is specified at 2 ms max (STM32F405 datasheet DS8626, table 34 tSU(HSE));
 * 100000 polls at 16 MHz is >= 6 ms. */
#define STM32_READY_POLLS 100000u

static bool WaitFor(uint32_t mask) {
  for (uint32_t i = 0; i < STM32_READY_POLLS; ++i) {
    if ((RCC_CR & mask) == mask) return true;
  }
  return false;
}

stm32_clocks stm32_clock_init(void) {
  stm32_clocks c = {STM32_CLOCK_HSI_16MHZ, 16000000u, 16000000u, 16000000u};
  /* After any reset HSION and HSIRDY read 1 on silicon (RM0090 §7.3.1, reset value
   * 0x0000XX83).  Zero means the RCC is not there: QEMU's netduinoplus2 runs its CPU at a
   * fixed 168 MHz whatever we write, so that is the rate to program SysTick for. */
  if ((RCC_CR & RCC_CR_HSIRDY) == 0) {
    c.source = STM32_CLOCK_RCC_SILENT;
    c.core_hz = 168000000u;
    c.apb2_hz = 84000000u;
    c.tim2_hz = 0; /* unknown: the emulator's timer clock is its own; timer.c measures it */
    return c;
  }
  RCC_CR |= RCC_CR_HSEON;
  if (!WaitFor(RCC_CR_HSERDY)) return c;
  /* PLL: f_vco = 25 MHz / M(25) * N(336) = 336 MHz; SYSCLK = /P(2) = 168 MHz; 48 MHz = /Q(7).
   * RM0090 §7.3.2 field layout: M[5:0], N[14:6], P[17:16] (0 = /2), SRC bit 22, Q[27:24]. */
  RCC_PLLCFGR = 25u | (336u << 6) | (0u << 16) | (1u << 22) | (7u << 24);
  RCC_CR |= RCC_CR_PLLON;
  if (!WaitFor(RCC_CR_PLLRDY)) return c;
  /* 5 wait states for 150-168 MHz at 2.7-3.6 V (RM0090 table 10), caches and prefetch on. */
  FLASH_ACR = 5u | (1u << 8) | (1u << 9) | (1u << 10);
  /* AHB /1, APB1 /4 (42 MHz, its maximum), APB2 /2 (84 MHz, its maximum), SW = PLL. */
  RCC_CFGR = (RCC_CFGR & ~0xFCF3u) | (0x5u << 10) | (0x4u << 13) | 0x2u;
  for (uint32_t i = 0; i < STM32_READY_POLLS; ++i) {
    if (((RCC_CFGR >> 2) & 0x3u) == 0x2u) {
      c.source = STM32_CLOCK_PLL_168MHZ;
      c.core_hz = 168000000u;
      c.apb2_hz = 84000000u;
      c.tim2_hz = 84000000u; /* APB1 42 MHz, x2 because its prescaler is not 1 (RM0090 §7.2) */
      return c;
    }
  }
  return c; /* SW never took: still on HSI */
}
