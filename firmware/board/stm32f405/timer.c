/* The board clock: TIM2 free-running at 1 MHz, read directly as board_now_ticks().
 *
 * Why a hardware counter rather than counting SysTick interrupts: a counter needs no
 * interrupt to advance, so nothing is lost while interrupts are masked, and under QEMU,
 * where a starved host thread delivers periodic timer interrupts late and drops the missed
 * periods, the counter still follows the emulator's virtual clock.  On silicon TIM2's input
 * is 84 MHz (prescaler 83).  Under QEMU its input clock is the emulator's own constant, so
 * it is measured against SysTick's down-counter (also virtual-clock based). */
#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"
#include "firmware/core/board.h"

#define SYST_MAX 0x00FFFFFFu /* SysTick is 24 bits */

static void Tim2Start(uint32_t prescaler) {
  RCC_APB1ENR |= RCC_APB1ENR_TIM2EN;
  TIM2_CR1 = 0;
  TIM2_PSC = prescaler;
  TIM2_ARR = 0xFFFFFFFFu;
  TIM2_EGR = 1u; /* UG: load the prescaler now, counter to 0 */
  TIM2_CR1 = 1u; /* CEN */
}

/* One TIM2 rate measurement over `window_cycles` core cycles counted by SysTick. */
static uint32_t MeasureOnce(uint32_t core_hz, uint32_t window_cycles) {
  uint32_t c0 = SYST_CVR;
  uint32_t t0 = TIM2_CNT;
  uint32_t cycles = 0;
  uint32_t t1 = t0;
  for (uint32_t guard = 0; guard < 10000000u && cycles < window_cycles; ++guard) {
    cycles = (c0 - SYST_CVR) & SYST_MAX;
    t1 = TIM2_CNT;
  }
  if (cycles == 0) return 0;
  return (uint32_t)((uint64_t)(t1 - t0) * core_hz / cycles);
}

/* TIM2 input clock in Hz: the median of 5 windows of 1 ms measured with SysTick counting
 * core cycles (no interrupt).  A window during which the emulator's CPU thread was
 * descheduled for longer than SysTick's 100 ms wrap comes out wrong; the median ignores up
 * to two such windows. */
static uint32_t MeasureTim2Hz(uint32_t core_hz) {
  SYST_RVR = SYST_MAX;
  SYST_CVR = 0;
  SYST_CSR = 0x5u; /* processor clock, enabled, no interrupt */
  Tim2Start(0);
  uint32_t r[5];
  for (int i = 0; i < 5; ++i) r[i] = MeasureOnce(core_hz, core_hz / 1000u);
  SYST_CSR = 0;
  for (int i = 1; i < 5; ++i) { /* insertion sort of 5 */
    for (int j = i; j > 0 && r[j - 1] > r[j]; --j) {
      uint32_t t = r[j];
      r[j] = r[j - 1];
      r[j - 1] = t;
    }
  }
  return r[2];
}

void stm32_timer_init(uint32_t core_hz, uint32_t tim2_hz) {
  if (tim2_hz == 0) tim2_hz = MeasureTim2Hz(core_hz);
  /* Round to the nearest whole MHz prescaler; below 1 MHz the timer is useless as a us clock,
   * so run it undivided (ticks then run slow and the host's clock sync reports the rate). */
  uint32_t prescaler = tim2_hz >= 1000000u ? (tim2_hz + 500000u) / 1000000u - 1u : 0u;
  if (prescaler > 0xFFFFu) prescaler = 0xFFFFu;
  Tim2Start(prescaler);
}

uint32_t board_now_ticks(void) { return TIM2_CNT; }
