/*
 * platform.h: what the closed-loop firmware (main.c) needs from the machine it runs on.
 *
 * Two implementations: mps2_an386/ (the Cortex-M4F board under QEMU: semihosting output,
 * SysTick, stack painting) and host/ (the same program built for the development machine,
 * to compare trajectories: stdout, no timer, no stack measurement).
 */
#ifndef FIRMWARE_PLATFORM_H
#define FIRMWARE_PLATFORM_H

#include <stdint.h>

/* Sets up the timer (and whatever else the machine needs) before the first read. */
void platform_init(void);

/* Writes a NUL-terminated text to the console, unchanged. */
void platform_write(const char *text);

/* A free-running tick counter: platform_ticks_elapsed(a, b) is the number of ticks from the
 * read a to the later read b, for intervals shorter than the counter's period (0.67 s of
 * virtual time on the target). The host build has no timer: every interval is 0. */
uint32_t platform_ticks(void);
uint32_t platform_ticks_elapsed(uint32_t start, uint32_t end);

/* Instructions per tick (0 if the platform does not count instructions). */
uint32_t platform_instructions_per_tick(void);

/* The check of that figure: runs a loop of exactly 2 * iterations instructions and returns
 * the ticks it took (0 on the host). */
uint32_t platform_calibration_ticks(uint32_t iterations);

/* Stack measurement around one call: platform_stack_paint() fills the free stack below the
 * caller with a pattern; platform_stack_depth() then returns how many bytes below the
 * caller's stack pointer were written since (the deepest word that lost the pattern), i.e.
 * the stack used by the calls made in between. Both must be called from the same function.
 * The host build returns 0. */
void platform_stack_paint(void);
uint32_t platform_stack_depth(void);

#endif /* FIRMWARE_PLATFORM_H */
