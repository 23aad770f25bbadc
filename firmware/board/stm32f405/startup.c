/* Reset entry and vector table (ARMv7-M ARM B1.5.3: entry 0 the initial SP, then the
 * exception handlers; RM0090 table 61 for the STM32F405's 82 interrupts). */
#include <stdint.h>

#include "firmware/board/stm32f405/stm32.h"

extern uint32_t _estack, _sidata, _sdata, _edata, _sbss, _ebss;
int main(void);
void USART1_IRQHandler(void);
void EXTI15_10_IRQHandler(void);

void Reset_Handler(void) {
  /* Lamps, trigger and lamp power low and driven before anything else, a few microseconds
   * after reset (firmware/README.md, "Power-up and reset"). */
  stm32_outputs_low_at_reset();
  uint32_t* src = &_sidata;
  for (uint32_t* dst = &_sdata; dst < &_edata;) *dst++ = *src++;
  for (uint32_t* dst = &_sbss; dst < &_ebss;) *dst++ = 0;
  main();
  for (;;) {
  }
}

/* Any fault or unexpected interrupt: every output low (lamps, trigger, lamp power: the
 * pulse train stops, so the lamp supply drops too), then spin until the watchdog
 * resets the chip (which then boots latched in WATCHDOG_RESET). */
void Fault_Handler(void) {
  stm32_all_outputs_off();
  for (;;) {
  }
}

#define IRQ_COUNT 82u
typedef void (*vector)(void);

/* Repeats without GNU range initialisers (-Wpedantic). */
#define F1 Fault_Handler
#define F2 F1, F1
#define F4 F2, F2
#define F8 F4, F4
#define F16 F8, F8
#define F32 F16, F16

__attribute__((section(".isr_vector"), used)) static const vector kVectors[16 + IRQ_COUNT] = {
    (vector)(uintptr_t)&_estack, Reset_Handler,
    F1, F1, F1, F1, F1,  /* NMI, HardFault, MemManage, BusFault, UsageFault */
    0, 0, 0, 0,          /* reserved */
    F1, F1, 0, F1,       /* SVCall, DebugMonitor, reserved, PendSV */
    F1,                  /* SysTick: polled, never interrupts */
    F32, F4, F1,         /* IRQ 0-36 */
    USART1_IRQHandler,   /* IRQ 37 */
    F2,                  /* IRQ 38-39 */
    EXTI15_10_IRQHandler, /* IRQ 40: EXTI lines 10-15 (X-sync is line 10) */
    F32, F8, F1,         /* IRQ 41-81 */
};
_Static_assert(sizeof(kVectors) / sizeof(kVectors[0]) == 16 + IRQ_COUNT, "vector count");
