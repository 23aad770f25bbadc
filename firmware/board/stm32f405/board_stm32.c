/* board.h on the STM32F405: lamps PE0-PE8, camera trigger PE9, X-sync input PE10
 * (pull-down, the flash contact pulls it high), door interlock PE11 (pull-up, the closed
 * door's switch pulls it low: a broken wire reads "open"), lamp current on PC0 = ADC1 ch 10. */
#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"
#include "firmware/core/board.h"
#include "protocol/messages.h"

#define LAMP_PINS 0x01FFu
#define TRIGGER_PIN (1u << 9)
#define XSYNC_PIN (1u << 10)
#define DOOR_PIN (1u << 11)

void stm32_gpio_init(void) {
  RCC_AHB1ENR |= (1u << 2) | (1u << 4); /* GPIOC, GPIOE */
  GPIO_BSRR(GPIOE_BASE) = (LAMP_PINS | TRIGGER_PIN) << 16; /* low before they drive */
  uint32_t moder = GPIO_MODER(GPIOE_BASE) & ~0x00FFFFFFu; /* PE0-PE11 */
  for (uint32_t pin = 0; pin < 10; ++pin) moder |= 1u << (2u * pin); /* outputs */
  GPIO_MODER(GPIOE_BASE) = moder; /* PE10, PE11 stay inputs (00) */
  GPIO_PUPDR(GPIOE_BASE) =
      (GPIO_PUPDR(GPIOE_BASE) & ~(0xFu << 20)) | (0x2u << 20) | (0x1u << 22);
  GPIO_MODER(GPIOC_BASE) |= 0x3u; /* PC0 analog */
}

void stm32_all_outputs_off(void) { GPIO_BSRR(GPIOE_BASE) = (LAMP_PINS | TRIGGER_PIN) << 16; }

void board_set_lamps(uint16_t mask) {
  /* One BSRR write sets and resets every lamp pin at once: no glitch, no read-modify-write. */
  uint32_t on = mask & LAMP_PINS;
  GPIO_BSRR(GPIOE_BASE) = on | ((LAMP_PINS & ~on) << 16);
}

void board_set_trigger(bool active) {
  GPIO_BSRR(GPIOE_BASE) = active ? TRIGGER_PIN : (TRIGGER_PIN << 16);
}

bool board_xsync_active(void) { return (GPIO_IDR(GPIOE_BASE) & XSYNC_PIN) != 0; }

bool board_door_open(void) { return (GPIO_IDR(GPIOE_BASE) & DOOR_PIN) != 0; }

void stm32_adc_init(void) {
  RCC_APB2ENR |= 1u << 8; /* ADC1 */
  /* ADCCLK = PCLK2 84 MHz / 4 = 21 MHz: the default /2 (42 MHz) exceeds the 36 MHz maximum
   * (DS8626 table 66). */
  ADC_CCR = (ADC_CCR & ~(0x3u << 16)) | (0x1u << 16);
  /* Channel 10 sampled 144 cycles: (144 + 12) / 21 MHz = 7.4 us per reading, short enough to
   * take every poll, long enough for the buffered current-sense amplifier's output. */
  ADC_SMPR1 = 0x6u;
  ADC_SQR3 = 10u;
  ADC_CR2 = ADC_CR2_ADON;
}

uint16_t board_lamp_current_ma(void) {
  ADC_CR2 |= ADC_CR2_SWSTART;
  for (uint32_t i = 0; i < 10000u; ++i) {
    if (ADC_SR & ADC_SR_EOC) {
      /* Current-sense amplifier: 0-3.3 V for 0-66 A (9 lamps x 6.25 A plus margin), 12 bit:
       * mA = raw * 66000 / 4095. */
      uint32_t raw = ADC_DR & 0xFFFu;
      return (uint16_t)(raw * 66000u / 4095u);
    }
  }
  return 0; /* no conversion: reported as 0 mA, which flags the step CURRENT_LOW */
}

void stm32_iwdg_start(void) {
  /* LSI ~32 kHz / 64 = 500 Hz; reload 250 = 0.5 s nominal (LSI spans 17-47 kHz,
   * DS8626 table 39: 0.34-0.94 s).  The main loop kicks it every iteration. */
  IWDG_KR = 0xCCCCu;
  IWDG_KR = 0x5555u;
  IWDG_PR = 4u;
  IWDG_RLR = 250u;
  IWDG_KR = 0xAAAAu;
}

void stm32_iwdg_kick(void) { IWDG_KR = 0xAAAAu; }

uint8_t stm32_reset_cause(void) {
  uint32_t csr = RCC_CSR;
  RCC_CSR |= RCC_CSR_RMVF;
  if (csr & (RCC_CSR_IWDGRSTF | RCC_CSR_WWDGRSTF)) return IMPASTO_RESET_WATCHDOG;
  if (csr & RCC_CSR_LPWRRSTF) return IMPASTO_RESET_LOW_POWER;
  if (csr & RCC_CSR_SFTRSTF) return IMPASTO_RESET_SOFTWARE;
  if (csr & RCC_CSR_PORRSTF) return IMPASTO_RESET_POWER_ON; /* POR also sets PIN and BOR */
  if (csr & RCC_CSR_BORRSTF) return IMPASTO_RESET_BROWNOUT;
  if (csr & RCC_CSR_PINRSTF) return IMPASTO_RESET_PIN;
  return IMPASTO_RESET_UNKNOWN;
}
