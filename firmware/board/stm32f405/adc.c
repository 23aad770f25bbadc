/* The lamp current: PC0 = ADC1 channel 10, behind a current-sense amplifier giving
 * 0-3.3 V for 0-66 A (9 lamps x 6.25 A plus margin).
 *
 * The core reads it on every poll (the stuck-lamp and over-current detectors), so a read
 * must not wait for a conversion.  ADC1 converts continuously instead (RM0090 §13.3.6:
 * with CONT a new conversion starts as each one ends) and a read takes the data register
 * whenever EOC says a conversion has ended since the last read; without EOC none has, so
 * the previous result stands, less than two conversion times (2 x 7.4 us) old.  DMA and EOCS
 * are 0, so there is no overrun stop (§13.8.1): DR simply holds the newest result. */
#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"
#include "firmware/core/board.h"

/* No end of conversion for this long (135 conversion times) means the ADC has stopped:
 * the reading is reported as 0 mA (the step is flagged CURRENT_LOW) and the conversions
 * are restarted. */
#define ADC_STALE_US 1000u
/* ADC power-up time tSTAB: 3 us max (DS8626 table 66). */
#define ADC_STAB_US 3u

static uint16_t g_current_ma;
static bool g_current_valid;
static uint32_t g_current_ticks; /* when g_current_ma was read, or the ADC last restarted */

void stm32_adc_init(void) {
  RCC_APB2ENR |= RCC_APB2ENR_ADC1EN;
  (void)RCC_APB2ENR;
  /* ADCCLK = PCLK2 84 MHz / 4 = 21 MHz: the default /2 (42 MHz) exceeds the 36 MHz maximum
   * (DS8626 table 66). */
  ADC_CCR = (ADC_CCR & ~(0x3u << 16)) | (0x1u << 16);
  /* Channel 10 sampled 144 cycles: (144 + 12) / 21 MHz = 7.4 us per conversion, long
   * enough for the buffered current-sense amplifier's output.  A sequence of one (SQR1's L
   * is 0 from reset). */
  ADC_SMPR1 = 0x6u;
  ADC_SQR3 = 10u;
  ADC_CR2 = ADC_CR2_ADON;
  uint32_t t0 = board_now_ticks();
  for (uint32_t guard = 0; guard < 100000u && board_now_ticks() - t0 <= ADC_STAB_US; ++guard) {
  }
  ADC_CR2 = ADC_CR2_ADON | ADC_CR2_CONT | ADC_CR2_SWSTART;
  g_current_ticks = board_now_ticks();
}

uint16_t board_lamp_current_ma(void) {
  uint32_t now = board_now_ticks();
  if (ADC_SR & ADC_SR_EOC) {
    /* 12 bit, right-aligned: mA = raw * 66000 / 4095.  Reading DR clears EOC. */
    uint32_t raw = ADC_DR & 0xFFFu;
    g_current_ma = (uint16_t)(raw * 66000u / 4095u);
    g_current_valid = true;
    g_current_ticks = now;
  } else if (now - g_current_ticks > ADC_STALE_US) {
    g_current_valid = false;
    g_current_ticks = now;
    ADC_CR2 |= ADC_CR2_SWSTART;
  }
  return g_current_valid ? g_current_ma : 0u;
}
