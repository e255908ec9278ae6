/*
 * bench_main.c: the host benchmark of a generated controller's <name>_step, either backend
 * (attitude-nmpc bench, verify/bench_harness.py; not part of the controller). Built with the
 * controller and the generated "bench_config.h" (templates/bench/bench_config.h.j2), which
 * binds it to the controller and holds the replayed inputs:
 *     BENCH_API_PREFIX   the controller's name and "_": BENCH_API(step) is <name>_step
 *     BENCH_REPEATS      controllers side by side, each timed on every step
 *     BENCH_WORK(info)   the work count printed per step (an expression of the info struct)
 *     BENCH_HAS_FREE     1: <name>_free releases what <name>_init allocated
 *     BENCH_STEPS, bench_x, bench_eta_d   the measured states and set points of a closed-loop
 *                        run of the controller, step by step
 * It replays those inputs through BENCH_REPEATS identical controllers: at every step, each of
 * them takes the step (timed alone with clock_gettime(CLOCK_MONOTONIC)) on the same input.
 * The controller is deterministic, so the measurements of a step time the same work, back to
 * back: their minimum is the step's cost without the preemptions and the cache pollution
 * that a shared machine adds to some of them. One untimed pass first (from <name>_init)
 * warms the caches and the branch predictors (and lets Ipopt set up its problem object);
 * the timed pass starts from <name>_init again, a fresh closed loop.
 * Prints one line per step: "step status work agree" and the BENCH_REPEATS times in ns
 * (agree: 1 if every controller returned the same status and torque).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>

#include "bench_config.h"

#define BENCH_PASTE2(a, b) a##b
#define BENCH_PASTE(a, b) BENCH_PASTE2(a, b)
#define BENCH_API(name) BENCH_PASTE(BENCH_API_PREFIX, name)

static BENCH_API(workspace) ws[BENCH_REPEATS];
static long long elapsed_ns[BENCH_STEPS][BENCH_REPEATS];
static int status[BENCH_STEPS];
static int work[BENCH_STEPS];
static int agree[BENCH_STEPS];

static long long now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000000000LL + (long long)t.tv_nsec;
}

/* One pass over the inputs from a fresh closed loop; 1 if an init failed. */
static int run(void)
{
    BENCH_API(real) u[BENCH_REPEATS][3];
    BENCH_API(info) info;
    int k, r, i;
    for (r = 0; r < BENCH_REPEATS; ++r) {
        if (BENCH_API(init)(&ws[r]) != 0) {
            return 1;
        }
    }
    for (k = 0; k < BENCH_STEPS; ++k) {
        agree[k] = 1;
        for (r = 0; r < BENCH_REPEATS; ++r) {
            const long long start = now_ns();
            const int s = BENCH_API(step)(&ws[r], bench_x[k], bench_eta_d[k], u[r], &info);
            elapsed_ns[k][r] = now_ns() - start;
            if (r == 0) {
                status[k] = s;
                work[k] = BENCH_WORK(info);
            }
            for (i = 0; i < 3; ++i) {
                agree[k] = agree[k] && s == status[k] && u[r][i] == u[0][i];
            }
        }
    }
    return 0;
}

int main(void)
{
    int k, r;
    if (run() != 0 || run() != 0) { /* the warm-up, then the timed pass */
        fprintf(stderr, "the controller's init failed\n");
        return 1;
    }
    for (k = 0; k < BENCH_STEPS; ++k) {
        printf("%d %d %d %d", k, status[k], work[k], agree[k]);
        for (r = 0; r < BENCH_REPEATS; ++r) {
            printf(" %lld", elapsed_ns[k][r]);
        }
        printf("\n");
    }
#if BENCH_HAS_FREE
    for (r = 0; r < BENCH_REPEATS; ++r) {
        BENCH_API(free)(&ws[r]);
    }
#endif
    return 0;
}
