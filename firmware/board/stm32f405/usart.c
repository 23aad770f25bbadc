/* USART1 at 115200 8N1.  RX: interrupt into a ring; when the ring is full the interrupt
 * masks RXNEIE and leaves the byte in DR (the host's retransmission covers what the
 * hardware then overruns), and the main loop unmasks once it has drained room.  TX: a ring
 * drained by the main loop whenever TXE is set, so a reply never blocks the sequencer.
 * Measured under QEMU: without the NVIC mask below, a 1 kB burst livelocked the firmware in
 * this handler about one run in three. */
#include <string.h>

#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"
#include "firmware/core/board.h"

#define RX_SIZE 256u /* powers of two: index & (SIZE-1) */
#define TX_SIZE 1024u

static volatile uint8_t g_rx[RX_SIZE];
static volatile uint16_t g_rx_head; /* written by the ISR */
static volatile uint16_t g_rx_tail; /* written by the main loop */
static volatile uint32_t g_rx_overruns;
static uint8_t g_tx[TX_SIZE];
static uint16_t g_tx_head;
static uint16_t g_tx_tail;

void stm32_usart_init(uint32_t apb2_hz, uint32_t baud) {
  RCC_AHB1ENR |= RCC_AHB1ENR_GPIOAEN;
  RCC_APB2ENR |= RCC_APB2ENR_USART1EN;
  /* PA9 TX, PA10 RX: alternate function 7 (datasheet DS8626 table 9). */
  GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(0xFu << 18)) | (0xAu << 18);
  GPIO_AFRH(GPIOA_BASE) = (GPIO_AFRH(GPIOA_BASE) & ~(0xFFu << 4)) | (0x77u << 4);
  /* Oversampling by 16: BRR holds USARTDIV in 1/16ths = f_pclk / baud (RM0090 §30.3.4). */
  USART_BRR = (apb2_hz + baud / 2u) / baud;
  USART_CR1 = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
  NVIC_IPR8(USART1_IRQN) = 0x40u; /* below X-sync (0x00): an edge's timestamp comes first */
  NVIC_ISER(USART1_IRQN / 32u) = 1u << (USART1_IRQN % 32u);
}

void USART1_IRQHandler(void) {
  while (USART_SR & (USART_SR_RXNE | USART_SR_ORE)) {
    uint16_t head = g_rx_head;
    if ((uint16_t)(head - g_rx_tail) >= RX_SIZE) {
      /* Full: stop taking bytes until the loop drains.  The NVIC line is masked too: QEMU's
       * USART (7.2) does not lower its interrupt when RXNEIE is cleared, and the still-high
       * level would re-enter this handler forever and starve the main loop. */
      USART_CR1 &= ~USART_CR1_RXNEIE;
      NVIC_ICER(USART1_IRQN / 32u) = 1u << (USART1_IRQN % 32u);
      return;
    }
    if (USART_SR & USART_SR_ORE) g_rx_overruns++;
    g_rx[head & (RX_SIZE - 1u)] = (uint8_t)USART_DR; /* reading DR clears RXNE and ORE */
    g_rx_head = (uint16_t)(head + 1u);
  }
}

size_t stm32_usart_read(uint8_t* out, size_t cap) {
  size_t n = 0;
  uint16_t tail = g_rx_tail;
  while (n < cap && tail != g_rx_head) {
    out[n++] = g_rx[tail & (RX_SIZE - 1u)];
    tail = (uint16_t)(tail + 1u);
  }
  g_rx_tail = tail;
  if ((USART_CR1 & USART_CR1_RXNEIE) == 0 && (uint16_t)(g_rx_head - tail) < RX_SIZE) {
    irq_disable(); /* CR1 is read-modify-written by the ISR too */
    USART_CR1 |= USART_CR1_RXNEIE;
    NVIC_ISER(USART1_IRQN / 32u) = 1u << (USART1_IRQN % 32u);
    irq_enable();
  }
  return n;
}

void stm32_usart_poll_tx(void) {
  while (g_tx_tail != g_tx_head && (USART_SR & USART_SR_TXE)) {
    USART_DR = g_tx[g_tx_tail & (TX_SIZE - 1u)];
    g_tx_tail = (uint16_t)(g_tx_tail + 1u);
  }
}

bool board_link_write(const uint8_t* data, size_t len) {
  if ((size_t)(TX_SIZE - (uint16_t)(g_tx_head - g_tx_tail)) < len) return false;
  for (size_t i = 0; i < len; ++i) {
    g_tx[g_tx_head & (TX_SIZE - 1u)] = data[i];
    g_tx_head = (uint16_t)(g_tx_head + 1u);
  }
  return true;
}
