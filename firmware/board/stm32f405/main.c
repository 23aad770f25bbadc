/* The STM32F405 lamp controller: bring-up, then one loop that moves bytes, runs the core
 * and feeds the watchdog.  The core's poll also pulses the lamp-power pin
 * (board_lamp_power), so a loop that stops drops the lamp supply within the monostable's
 * period, long before the watchdog resets the chip; the core then latches
 * IMPASTO_SHUTDOWN_WATCHDOG_RESET at boot. */
#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"
#include "firmware/core/board.h"
#include "firmware/core/core.h"

static fw_core g_core;

int main(void) {
  stm32_gpio_init(); /* outputs already low since Reset_Handler; inputs' pulls */
  stm32_clocks clocks = stm32_clock_init();
  stm32_timer_init(clocks.core_hz, clocks.tim2_hz);
  uint8_t cause = stm32_reset_cause();
  stm32_bor_init(); /* before the watchdog: a first-boot option write takes a while */
  stm32_usart_init(clocks.apb2_hz, 115200u);
  stm32_adc_init();
  stm32_xsync_init();
  stm32_iwdg_start();
  /* Calls board_persist_region for the dose store. */
  fw_core_init(&g_core, IMPASTO_BOARD_STM32F405, cause, board_now_ticks());
  for (;;) {
    uint8_t buf[64];
    size_t n = stm32_usart_read(buf, sizeof buf);
    if (n > 0) fw_core_rx(&g_core, buf, (uint32_t)n, board_now_ticks());
    fw_core_poll(&g_core, board_now_ticks());
    stm32_usart_poll_tx();
    stm32_iwdg_kick();
  }
}
