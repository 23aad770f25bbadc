/* The STM32F405 board's internal interfaces (between its own files). */
#ifndef IMPASTO_FIRMWARE_STM32F405_STM32_H_
#define IMPASTO_FIRMWARE_STM32F405_STM32_H_

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef enum {
  STM32_CLOCK_PLL_168MHZ = 0,  /* HSE 25 MHz -> PLL -> 168 MHz (the Netduino Plus 2 crystal) */
  STM32_CLOCK_HSI_16MHZ = 1,   /* HSE or PLL never became ready: stayed on the internal RC */
  STM32_CLOCK_RCC_SILENT = 2,  /* RCC reads back 0 (an emulator's stub): assume 168 MHz */
} stm32_clock_source;

typedef struct {
  stm32_clock_source source;
  uint32_t core_hz;
  uint32_t apb2_hz;
  uint32_t tim2_hz; /* TIM2's input clock; 0 when it must be measured */
} stm32_clocks;

stm32_clocks stm32_clock_init(void);
/* Starts TIM2 as the free-running 1 MHz board clock (board_now_ticks).  When tim2_hz is 0
 * its input rate is measured against SysTick first. */
void stm32_timer_init(uint32_t core_hz, uint32_t tim2_hz);
void stm32_usart_init(uint32_t apb2_hz, uint32_t baud);
/* Copies up to `cap` received bytes out of the RX ring; re-enables RX when room is back. */
size_t stm32_usart_read(uint8_t* out, size_t cap);
/* Moves queued TX bytes into the data register while it is empty; never blocks. */
void stm32_usart_poll_tx(void);
void stm32_gpio_init(void);
void stm32_adc_init(void);
void stm32_iwdg_start(void);
void stm32_iwdg_kick(void);
uint8_t stm32_reset_cause(void); /* an impasto_reset_cause; clears the flags */
void stm32_all_outputs_off(void);

#endif /* IMPASTO_FIRMWARE_STM32F405_STM32_H_ */
