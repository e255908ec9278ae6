/*
 * platform_mps2.c: platform.h for QEMU's mps2-an386 (Cortex-M4F).
 *
 * Time: SysTick, clocked by the core clock (CLKSOURCE = 1), which QEMU's mps2 boards run at
 * 25 MHz. Under `-icount shift=0` QEMU advances its virtual clock by 2^0 = 1 ns per executed
 * instruction, so one SysTick tick (40 ns) is 40 instructions: the counter measures
 * instructions, with a resolution of 40, not cycles (QEMU has no pipeline or wait states).
 * The 24-bit counter wraps every 2^24 ticks (0.67 s of virtual time).
 */
#include "platform.h"

#include "semihosting.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u) /* control and status */
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u) /* reload value */
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u) /* current value (counts down) */
#define SYST_CSR_ENABLE (1u << 0)
#define SYST_CSR_CLKSOURCE_CORE (1u << 2)
#define SYSTICK_MASK 0x00FFFFFFu

#define CORE_CLOCK_HZ 25000000u        /* SYSCLK of QEMU's mps2 boards */
#define INSTRUCTIONS_PER_SECOND 1000000000u /* -icount shift=0: 1 ns per instruction */

#define STACK_PATTERN 0x5AA5C33Cu
#define STACK_WINDOW 8192u /* bytes painted below the caller: far above the 1 KiB budget */

extern uint32_t __stack_limit__[];

void platform_init(void)
{
    SYST_CSR = 0u;
    SYST_RVR = SYSTICK_MASK;
    SYST_CVR = 0u; /* any write clears the counter; it reloads on the next tick */
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_CLKSOURCE_CORE;
}

void platform_write(const char *text)
{
    semihosting_write0(text);
}

uint32_t platform_ticks(void)
{
    /* SysTick counts down; its complement counts up. */
    return SYSTICK_MASK - (SYST_CVR & SYSTICK_MASK);
}

uint32_t platform_ticks_elapsed(uint32_t start, uint32_t end)
{
    return (end - start) & SYSTICK_MASK;
}

uint32_t platform_instructions_per_tick(void)
{
    return INSTRUCTIONS_PER_SECOND / CORE_CLOCK_HZ;
}

uint32_t platform_calibration_ticks(uint32_t iterations)
{
    const uint32_t start = platform_ticks();
    /* Two instructions per iteration: subs and the taken (last: not taken) branch. */
    __asm__ volatile("1:\n"
                     "subs %0, %0, #1\n"
                     "bne 1b\n"
                     : "+r"(iterations)
                     :
                     : "cc");
    return platform_ticks_elapsed(start, platform_ticks());
}

/* ---- stack painting ------------------------------------------------------------------ */

static uint32_t *painted_low;   /* lowest painted word */
static uintptr_t caller_sp;     /* the caller's stack pointer when it painted */

static uintptr_t current_sp(void)
{
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

/* Entered by a branch from platform_stack_paint with the caller's sp in r0 (see below). */
void mps2_stack_paint_below(uintptr_t sp_at_call);
void mps2_stack_paint_below(uintptr_t sp_at_call)
{
    uintptr_t low = sp_at_call - STACK_WINDOW;
    if (low < (uintptr_t)__stack_limit__) {
        low = (uintptr_t)__stack_limit__;
    }
    caller_sp = sp_at_call;
    painted_low = (uint32_t *)low;
    /* Everything below this function's own frame, with a margin for the loop itself. */
    uint32_t *end = (uint32_t *)((current_sp() - 16u) & ~(uintptr_t)3u);
    for (uint32_t *word = painted_low; word < end; ++word) {
        *word = STACK_PATTERN;
    }
}

uint32_t mps2_stack_depth_below(uintptr_t sp_at_call);
uint32_t mps2_stack_depth_below(uintptr_t sp_at_call)
{
    if (painted_low == 0 || sp_at_call != caller_sp) {
        return 0u; /* not painted, or not called from the function that painted */
    }
    const uint32_t *word = painted_low;
    while ((uintptr_t)word < caller_sp && *word == STACK_PATTERN) {
        ++word;
    }
    return (uint32_t)(caller_sp - (uintptr_t)word);
}

/*
 * A `bl` does not move sp, so at the first instruction of these two functions sp is the
 * caller's: they pass it on in r0 and branch (not call) to the C code, which returns
 * straight to the caller.
 */
__attribute__((naked)) void platform_stack_paint(void)
{
    __asm__ volatile("mov r0, sp\n"
                     "b mps2_stack_paint_below\n");
}

__attribute__((naked)) uint32_t platform_stack_depth(void)
{
    __asm__ volatile("mov r0, sp\n"
                     "b mps2_stack_depth_below\n");
}
