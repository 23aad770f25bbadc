/* STM32F405 register addresses used by this board, from RM0090 (STM32F405/415 reference
 * manual, rev 19): memory map §2.3, FLASH §3.9, PWR §5.4, RCC §7.3, GPIO §8.4, SYSCFG
 * §9.2, EXTI §12.3, ADC §13.13, IWDG §21.4, USART §30.6; SysTick and NVIC from the
 * ARMv7-M Architecture Reference Manual B3.3, B3.4.  Written out by hand: no vendor
 * headers. */
#ifndef IMPASTO_FIRMWARE_STM32F405_REGS_H_
#define IMPASTO_FIRMWARE_STM32F405_REGS_H_

#include <stdint.h>

#define REG32(addr) (*(volatile uint32_t*)(addr))

/* RCC */
#define RCC_BASE 0x40023800u
#define RCC_CR REG32(RCC_BASE + 0x00u)
#define RCC_PLLCFGR REG32(RCC_BASE + 0x04u)
#define RCC_CFGR REG32(RCC_BASE + 0x08u)
#define RCC_AHB1ENR REG32(RCC_BASE + 0x30u)
#define RCC_APB1ENR REG32(RCC_BASE + 0x40u)
#define RCC_APB2ENR REG32(RCC_BASE + 0x44u)
#define RCC_CSR REG32(RCC_BASE + 0x74u)
#define RCC_CR_HSION (1u << 0)
#define RCC_CR_HSIRDY (1u << 1)
#define RCC_CR_HSEON (1u << 16)
#define RCC_CR_HSERDY (1u << 17)
#define RCC_CR_PLLON (1u << 24)
#define RCC_CR_PLLRDY (1u << 25)
#define RCC_CSR_RMVF (1u << 24)
#define RCC_CSR_BORRSTF (1u << 25)
#define RCC_CSR_PINRSTF (1u << 26)
#define RCC_CSR_PORRSTF (1u << 27)
#define RCC_CSR_SFTRSTF (1u << 28)
#define RCC_CSR_IWDGRSTF (1u << 29)
#define RCC_CSR_WWDGRSTF (1u << 30)
#define RCC_CSR_LPWRRSTF (1u << 31)
/* Clock enables: AHB1ENR §7.3.10, APB1ENR §7.3.13, APB2ENR §7.3.14. */
#define RCC_AHB1ENR_GPIOAEN (1u << 0)
#define RCC_AHB1ENR_GPIOCEN (1u << 2)
#define RCC_AHB1ENR_GPIOEEN (1u << 4)
#define RCC_AHB1ENR_BKPSRAMEN (1u << 18)
#define RCC_APB1ENR_TIM2EN (1u << 0)
#define RCC_APB1ENR_PWREN (1u << 28)
#define RCC_APB2ENR_USART1EN (1u << 4)
#define RCC_APB2ENR_ADC1EN (1u << 8)
#define RCC_APB2ENR_SYSCFGEN (1u << 14)

/* FLASH interface: wait states must be raised before the clock is (ACR); the option bytes
 * are changed through OPTKEYR / OPTCR (§3.7.2, registers §3.9). */
#define FLASH_IF_BASE 0x40023C00u
#define FLASH_ACR REG32(FLASH_IF_BASE + 0x00u)
#define FLASH_OPTKEYR REG32(FLASH_IF_BASE + 0x08u)
#define FLASH_SR REG32(FLASH_IF_BASE + 0x0Cu)
#define FLASH_OPTCR REG32(FLASH_IF_BASE + 0x14u)
#define FLASH_OPTKEY1 0x08192A3Bu
#define FLASH_OPTKEY2 0x4C5D6E7Fu
#define FLASH_SR_ERRORS 0xF2u /* OPERR, WRPERR, PGAERR, PGPERR, PGSERR (write 1 to clear) */
#define FLASH_SR_BSY (1u << 16)
#define FLASH_OPTCR_OPTLOCK (1u << 0)
#define FLASH_OPTCR_OPTSTRT (1u << 1)
#define FLASH_OPTCR_BOR_LEV_MASK (0x3u << 2)
#define FLASH_OPTCR_BOR_LEV_3 (0x0u << 2) /* 00: level 3, 2.70-3.60 V; 11 (reset): BOR off */

/* PWR (§5.4.1): DBP lifts the backup domain's write protection (RTC, BKPSRAM). */
#define PWR_CR REG32(0x40007000u)
#define PWR_CR_DBP (1u << 8)

/* Backup SRAM: 4 KiB on AHB1 (§2.3 memory map, §5.1.2).  A system reset leaves it alone; it
 * is lost with VDD unless VBAT and the backup regulator hold it, and erased by a backup
 * domain reset or a read-protection regression. */
#define BKPSRAM_BASE 0x40024000u
#define BKPSRAM_BYTES 4096u

/* GPIO */
#define GPIOA_BASE 0x40020000u
#define GPIOC_BASE 0x40020800u
#define GPIOE_BASE 0x40021000u
#define GPIO_MODER(b) REG32((b) + 0x00u)
#define GPIO_PUPDR(b) REG32((b) + 0x0Cu)
#define GPIO_IDR(b) REG32((b) + 0x10u)
#define GPIO_BSRR(b) REG32((b) + 0x18u)
#define GPIO_AFRH(b) REG32((b) + 0x24u)

/* USART1 (APB2): the one QEMU's netduinoplus2 wires to the first -serial/-chardev. */
#define USART1_BASE 0x40011000u
#define USART_SR REG32(USART1_BASE + 0x00u)
#define USART_DR REG32(USART1_BASE + 0x04u)
#define USART_BRR REG32(USART1_BASE + 0x08u)
#define USART_CR1 REG32(USART1_BASE + 0x0Cu)
#define USART_SR_ORE (1u << 3)
#define USART_SR_RXNE (1u << 5)
#define USART_SR_TXE (1u << 7)
#define USART_CR1_RE (1u << 2)
#define USART_CR1_TE (1u << 3)
#define USART_CR1_RXNEIE (1u << 5)
#define USART_CR1_UE (1u << 13)
#define USART1_IRQN 37u

/* ADC1 */
#define ADC1_BASE 0x40012000u
#define ADC_SR REG32(ADC1_BASE + 0x00u)
#define ADC_CR2 REG32(ADC1_BASE + 0x08u)
#define ADC_SMPR1 REG32(ADC1_BASE + 0x0Cu)
#define ADC_SQR3 REG32(ADC1_BASE + 0x34u)
#define ADC_DR REG32(ADC1_BASE + 0x4Cu)
#define ADC_CCR REG32(0x40012304u) /* common to the three ADCs */
#define ADC_SR_EOC (1u << 1)
#define ADC_CR2_ADON (1u << 0)
#define ADC_CR2_CONT (1u << 1)
#define ADC_CR2_SWSTART (1u << 30)

/* SYSCFG (APB2): EXTICR3 (§9.2.5) routes EXTI lines 8-11 to a port, 4 bits each. */
#define SYSCFG_BASE 0x40013800u
#define SYSCFG_EXTICR3 REG32(SYSCFG_BASE + 0x10u)
#define SYSCFG_EXTICR_PORTE 0x4u

/* EXTI (§12.3): one bit per line in each register; PR is cleared by writing 1. */
#define EXTI_BASE 0x40013C00u
#define EXTI_IMR REG32(EXTI_BASE + 0x00u)
#define EXTI_RTSR REG32(EXTI_BASE + 0x08u)
#define EXTI_FTSR REG32(EXTI_BASE + 0x0Cu)
#define EXTI_PR REG32(EXTI_BASE + 0x14u)
#define EXTI15_10_IRQN 40u /* RM0090 table 61: lines 10-15 share one vector */

/* IWDG */
#define IWDG_KR REG32(0x40003000u)
#define IWDG_PR REG32(0x40003004u)
#define IWDG_RLR REG32(0x40003008u)

/* TIM2: a 32-bit general-purpose timer on APB1 */
#define TIM2_BASE 0x40000000u
#define TIM2_CR1 REG32(TIM2_BASE + 0x00u)
#define TIM2_EGR REG32(TIM2_BASE + 0x14u)
#define TIM2_CNT REG32(TIM2_BASE + 0x24u)
#define TIM2_PSC REG32(TIM2_BASE + 0x28u)
#define TIM2_ARR REG32(TIM2_BASE + 0x2Cu)

/* Cortex-M4 core peripherals */
#define SYST_CSR REG32(0xE000E010u)
#define SYST_RVR REG32(0xE000E014u)
#define SYST_CVR REG32(0xE000E018u)
#define NVIC_ISER(n) REG32(0xE000E100u + 4u * (n))
#define NVIC_ICER(n) REG32(0xE000E180u + 4u * (n))
/* One priority byte per interrupt (B3.4.9 NVIC_IPRn); the F405 implements the top 4 bits,
 * lower is more urgent. */
#define NVIC_IPR8(irq) (*(volatile uint8_t*)(0xE000E400u + (irq)))

static inline void irq_disable(void) { __asm__ volatile("cpsid i" ::: "memory"); }
static inline void irq_enable(void) { __asm__ volatile("cpsie i" ::: "memory"); }

#endif /* IMPASTO_FIRMWARE_STM32F405_REGS_H_ */
