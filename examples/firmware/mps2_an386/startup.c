/*
 * startup.c: vector table and reset handler of the Cortex-M4F firmware (mps2-an386).
 *
 * Reset: enable the FPU (CPACR), copy .data from its load address, zero .bss, call main,
 * and end the semihosting session with main's return value. No interrupt is enabled; a
 * fault stops QEMU with a non-zero status.
 */
#include <stdint.h>

#include "semihosting.h"

extern uint32_t __data_start__[], __data_end__[], __data_load__[];
extern uint32_t __bss_start__[], __bss_end__[];
extern uint32_t __stack_top__[];

int main(void);
void Reset_Handler(void);
void startup_c(void);
static void fault_handler(void);

/*
 * The first code after reset. It must enable the FPU before any C code runs, because the
 * compiler may use the FPU registers in any function (even for integer spills); so it is
 * written in assembly and only then calls startup_c. CPACR (0xE000ED88) bits 20-23: full
 * access to coprocessors 10 and 11, i.e. the FPU (ARMv7-M ARM, B3.2.20).
 */
__attribute__((naked)) void Reset_Handler(void)
{
    __asm__ volatile(
        "ldr r0, =0xE000ED88\n"
        "ldr r1, [r0]\n"
        "orr r1, r1, #(0xF << 20)\n"
        "str r1, [r0]\n"
        "dsb\n"
        "isb\n"
        "b startup_c\n");
}

void startup_c(void)
{
    const uint32_t *source = __data_load__;
    for (uint32_t *word = __data_start__; word < __data_end__; ++word) {
        *word = *source++;
    }
    for (uint32_t *word = __bss_start__; word < __bss_end__; ++word) {
        *word = 0u;
    }
    semihosting_exit(main());
}

static void fault_handler(void)
{
    semihosting_write0("firmware: fault (NMI, HardFault, MemManage, BusFault or UsageFault)\n");
    semihosting_exit(70);
}

typedef void (*vector_t)(void);

/* The initial stack pointer, then the 15 system exceptions (ARMv7-M ARM, B1.5.2). */
struct vector_table {
    uint32_t *initial_stack_pointer;
    vector_t exceptions[15];
};

__attribute__((section(".vectors"), used)) static const struct vector_table vector_table = {
    __stack_top__, {
    Reset_Handler,
    fault_handler, /* NMI */
    fault_handler, /* HardFault */
    fault_handler, /* MemManage */
    fault_handler, /* BusFault */
    fault_handler, /* UsageFault */
    0, 0, 0, 0,    /* reserved */
    fault_handler, /* SVCall */
    fault_handler, /* DebugMonitor */
    0,             /* reserved */
    fault_handler, /* PendSV */
    fault_handler, /* SysTick (its interrupt is never enabled) */
}};
