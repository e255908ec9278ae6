/*
 * check.h: the counting assertion of the C unit tests (tests/c/runtime, tests/c/rti). Each
 * test program includes it once: check() counts every check, prints one line per failure,
 * and main() reports `checks` and `failures` and exits 1 on any failure.
 */
#ifndef NMPC_TEST_CHECK_H
#define NMPC_TEST_CHECK_H

#include <stdio.h>

static int failures = 0;
static int checks = 0;

static void check(int ok, const char *test, const char *what, double value)
{
    ++checks;
    if (!ok) {
        ++failures;
        printf("FAIL %s: %s (%g)\n", test, what, value);
    }
}

#endif /* NMPC_TEST_CHECK_H */
