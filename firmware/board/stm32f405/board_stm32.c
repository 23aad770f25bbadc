/* board.h on the STM32F405, the pins: lamps PE0-PE8, camera trigger PE9, master lamp power
 * PE12 (a pulse train into a retriggerable monostable), door interlock PE11 (pull-up, the
 * closed door's switch pulls it low: a broken wire reads "open").  X-sync (PE10) is in
 * xsync.c, the lamp current in adc.c, reset and persistence in power.c. */
#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"
#include "firmware/core/board.h"

/* MODER: 2 bits per pin, 01 = general-purpose output (RM0090 §8.4.1); worked out at compile
 * time, so the reset path is a handful of instructions. */
#define MODER_OUT(pins, n) ((((pins) >> (n)) & 1u) << (2u * (n)))
#define MODER_OUTPUTS(p)                                                                 \
  (MODER_OUT(p, 0) | MODER_OUT(p, 1) | MODER_OUT(p, 2) | MODER_OUT(p, 3) | MODER_OUT(p, 4) | \
   MODER_OUT(p, 5) | MODER_OUT(p, 6) | MODER_OUT(p, 7) | MODER_OUT(p, 8) | MODER_OUT(p, 9) | \
   MODER_OUT(p, 10) | MODER_OUT(p, 11) | MODER_OUT(p, 12) | MODER_OUT(p, 13) |             \
   MODER_OUT(p, 14) | MODER_OUT(p, 15))
#define OUTPUT_MODER MODER_OUTPUTS(STM32_OUTPUT_PINS)
#define OUTPUT_MODER_MASK (3u * OUTPUT_MODER)
_Static_assert(OUTPUT_MODER == 0x01055555u, "PE0-PE9 and PE12 are outputs");

/* Runs before .data/.bss are set up: registers and constants only.  From reset until here
 * every pin is a floating input (RM0090 §8.3.1), which is why each output has an external
 * pull-down (firmware/README.md, "Power-up and reset"). */
void stm32_outputs_low_at_reset(void) {
  RCC_AHB1ENR |= RCC_AHB1ENR_GPIOEEN;
  /* Read back: the clock enable has reached the RCC before the first GPIOE access (STM32F40x
   * errata ES0182, "Delay after an RCC peripheral clock enabling"). */
  (void)RCC_AHB1ENR;
  GPIO_BSRR(GPIOE_BASE) = STM32_OUTPUT_PINS << 16; /* output latch low before it drives */
  GPIO_MODER(GPIOE_BASE) = (GPIO_MODER(GPIOE_BASE) & ~OUTPUT_MODER_MASK) | OUTPUT_MODER;
}

void stm32_gpio_init(void) {
  RCC_AHB1ENR |= RCC_AHB1ENR_GPIOCEN | RCC_AHB1ENR_GPIOEEN;
  (void)RCC_AHB1ENR;
  GPIO_BSRR(GPIOE_BASE) = STM32_OUTPUT_PINS << 16;
  /* PE10, PE11 inputs (00); the outputs as set at reset. */
  GPIO_MODER(GPIOE_BASE) =
      (GPIO_MODER(GPIOE_BASE) & ~(OUTPUT_MODER_MASK | (0xFu << 20))) | OUTPUT_MODER;
  /* PUPDR (§8.4.4): PE10 pull-down (10), PE11 pull-up (01). */
  GPIO_PUPDR(GPIOE_BASE) =
      (GPIO_PUPDR(GPIOE_BASE) & ~(0xFu << 20)) | (0x2u << 20) | (0x1u << 22);
  GPIO_MODER(GPIOC_BASE) |= 0x3u; /* PC0 analog */
}

void stm32_all_outputs_off(void) { GPIO_BSRR(GPIOE_BASE) = STM32_OUTPUT_PINS << 16; }

void board_set_lamps(uint16_t mask) {
  /* One BSRR write sets and resets every lamp pin at once: no glitch, no read-modify-write. */
  uint32_t on = mask & STM32_LAMP_PINS;
  GPIO_BSRR(GPIOE_BASE) = on | ((STM32_LAMP_PINS & ~on) << 16);
}

void board_set_trigger(bool active) {
  GPIO_BSRR(GPIOE_BASE) = active ? STM32_TRIGGER_PIN : (STM32_TRIGGER_PIN << 16);
}

/* Software-toggled from the main loop on purpose: a timer's PWM output would go on pulsing
 * while the CPU is stuck in a loop or a fault handler, and the monostable would keep the
 * lamp supply on until the watchdog bites (0.5 s).  The phase is kept here rather than read
 * back from ODR, so the pin alternates even where ODR does not read back (QEMU's GPIO stub
 * reads 0), and every write is a whole BSRR set or reset. */
static bool g_power_phase;

void board_lamp_power(bool enable) {
  g_power_phase = enable && !g_power_phase;
  GPIO_BSRR(GPIOE_BASE) = g_power_phase ? STM32_LAMP_POWER_PIN : (STM32_LAMP_POWER_PIN << 16);
}

bool board_door_open(void) { return (GPIO_IDR(GPIOE_BASE) & STM32_DOOR_PIN) != 0; }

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
