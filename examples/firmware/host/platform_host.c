/*
 * platform_host.c: platform.h for the development machine. The same closed loop as on the
 * target, to compare the trajectories; no timer and no stack measurement.
 */
#include "platform.h"

#include <stdio.h>

void platform_init(void)
{
}

void platform_write(const char *text)
{
    fputs(text, stdout);
}

uint32_t platform_ticks(void)
{
    return 0u;
}

uint32_t platform_ticks_elapsed(uint32_t start, uint32_t end)
{
    return end - start;
}

uint32_t platform_instructions_per_tick(void)
{
    return 0u;
}

uint32_t platform_calibration_ticks(uint32_t iterations)
{
    (void)iterations;
    return 0u;
}

void platform_stack_paint(void)
{
}

uint32_t platform_stack_depth(void)
{
    return 0u;
}
