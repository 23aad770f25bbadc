/* The STM32F405 board's internal interfaces (between its own files). */
#ifndef IMPASTO_FIRMWARE_STM32F405_STM32_H_
#define IMPASTO_FIRMWARE_STM32F405_STM32_H_

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Port E pins (firmware/README.md, "STM32F405 board").  Outputs: lamps PE0-PE8, camera
 * trigger PE9, master lamp power PE12 (a pulse train, "Lamp power").  Inputs: X-sync PE10
 * (pull-down, EXTI line 10), door PE11 (pull-up). */
#define STM32_LAMP_PINS 0x01FFu
#define STM32_TRIGGER_PIN (1u << 9)
#define STM32_XSYNC_PIN (1u << 10)
#define STM32_DOOR_PIN (1u << 11)
#define STM32_LAMP_POWER_PIN (1u << 12)
#define STM32_OUTPUT_PINS (STM32_LAMP_PINS | STM32_TRIGGER_PIN | STM32_LAMP_POWER_PIN)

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

/* Drives every output pin low and makes it an output.  Called first thing in Reset_Handler,
 * before .data and .bss exist: it touches registers only. */
void stm32_outputs_low_at_reset(void);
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
/* ADC1 converting PC0 continuously (needs the timer running). */
void stm32_adc_init(void);
/* X-sync edges on PE10 by EXTI line 10 into the queue board_xsync_pop_edge drains. */
void stm32_xsync_init(void);
/* Programs the brown-out reset to level 3 in the option bytes if it is not already (needs
 * the timer running; before the watchdog starts: the write can take a while). */
void stm32_bor_init(void);
void stm32_iwdg_start(void);
void stm32_iwdg_kick(void);
uint8_t stm32_reset_cause(void); /* an impasto_reset_cause; clears the flags */
void stm32_all_outputs_off(void);

#endif /* IMPASTO_FIRMWARE_STM32F405_STM32_H_ */
