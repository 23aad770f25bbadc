/* STM32F405 register addresses used by this board, from RM0090 (STM32F405/415 reference
 * manual, rev 19): memory map §2.3, RCC §7.3, GPIO §8.4, ADC §13.13, IWDG §21.4, USART
 * §30.6, FLASH §3.9; SysTick and NVIC from the ARMv7-M Architecture Reference Manual B3.3,
 * B3.4.  Written out by hand: no vendor headers. */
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

/* FLASH interface: wait states must be raised before the clock is. */
#define FLASH_ACR REG32(0x40023C00u)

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
#define ADC_CR2_SWSTART (1u << 30)

/* IWDG */
#define IWDG_KR REG32(0x40003000u)
#define IWDG_PR REG32(0x40003004u)
#define IWDG_RLR REG32(0x40003008u)

/* TIM2: a 32-bit general-purpose timer on APB1 */
#define RCC_APB1ENR REG32(RCC_BASE + 0x40u)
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

static inline void irq_disable(void) { __asm__ volatile("cpsid i" ::: "memory"); }
static inline void irq_enable(void) { __asm__ volatile("cpsie i" ::: "memory"); }

#endif /* IMPASTO_FIRMWARE_STM32F405_REGS_H_ */
