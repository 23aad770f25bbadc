/* Camera X-sync on PE10 (pull-down; the flash contact closes to 3.3 V while the shutter is
 * fully open).  Both edges interrupt through EXTI line 10 and are timestamped in the
 * handler, so a slow main loop still gets each edge at the microsecond it happened; the
 * main loop drains them with board_xsync_pop_edge. */
#include "firmware/board/stm32f405/regs.h"
#include "firmware/board/stm32f405/stm32.h"
#include "firmware/core/board.h"

#define XSYNC_LINE (1u << 10) /* EXTI line n takes pin n of the port SYSCFG selects */
#define EDGE_QUEUE 8u         /* a power of two; one exposure makes two edges */

static volatile board_edge g_edges[EDGE_QUEUE];
static volatile uint8_t g_edge_head; /* written by the handler */
static volatile uint8_t g_edge_tail; /* written by the main loop */
/* Edges lost to a full queue (the newest are dropped, so the queue keeps the order of
 * what it holds): a bouncing contact or a main loop that stopped draining. */
static volatile uint32_t g_edges_dropped;

void stm32_xsync_init(void) {
  RCC_APB2ENR |= RCC_APB2ENR_SYSCFGEN;
  (void)RCC_APB2ENR;
  /* EXTI10 from port E (RM0090 §9.2.5, §12.2.5); interrupt on both edges (§12.3.3-4). */
  SYSCFG_EXTICR3 = (SYSCFG_EXTICR3 & ~(0xFu << 8)) | (SYSCFG_EXTICR_PORTE << 8);
  EXTI_RTSR |= XSYNC_LINE;
  EXTI_FTSR |= XSYNC_LINE;
  EXTI_PR = XSYNC_LINE; /* an edge from before this point has no meaning */
  EXTI_IMR |= XSYNC_LINE;
  /* Most urgent of the board's interrupts, so a USART burst cannot delay a timestamp. */
  NVIC_IPR8(EXTI15_10_IRQN) = 0x00u;
  NVIC_ISER(EXTI15_10_IRQN / 32u) = 1u << (EXTI15_10_IRQN % 32u);
}

void EXTI15_10_IRQHandler(void) {
  uint32_t now = board_now_ticks(); /* first: the timestamp is the point of this handler */
  if ((EXTI_PR & XSYNC_LINE) == 0) return;
  /* Clear, then read back so the write has reached the EXTI before the exception returns
   * (otherwise the still-pending line re-enters once, harmlessly finding PR clear). */
  EXTI_PR = XSYNC_LINE;
  (void)EXTI_PR;
  /* The level after the edge, not the edge's direction: a contact that bounced back
   * within the handler's latency gives two entries of the same (final) level. */
  bool closed = (GPIO_IDR(GPIOE_BASE) & STM32_XSYNC_PIN) != 0;
  uint8_t head = g_edge_head;
  if ((uint8_t)(head - g_edge_tail) >= EDGE_QUEUE) {
    g_edges_dropped++;
    return;
  }
  g_edges[head & (EDGE_QUEUE - 1u)].ticks = now;
  g_edges[head & (EDGE_QUEUE - 1u)].closed = closed;
  g_edge_head = (uint8_t)(head + 1u); /* published after the entry is whole */
}

bool board_xsync_active(void) { return (GPIO_IDR(GPIOE_BASE) & STM32_XSYNC_PIN) != 0; }

bool board_xsync_pop_edge(board_edge* out) {
  uint8_t tail = g_edge_tail;
  if (tail == g_edge_head) return false;
  out->ticks = g_edges[tail & (EDGE_QUEUE - 1u)].ticks;
  out->closed = g_edges[tail & (EDGE_QUEUE - 1u)].closed;
  g_edge_tail = (uint8_t)(tail + 1u); /* frees the slot only after it was copied */
  return true;
}
