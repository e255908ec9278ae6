/*
 * Timing harness for the QCQP solver: solves one problem `repeats` times and stores the
 * duration of each solve (clock_gettime, CLOCK_MONOTONIC), so that no Python runs inside
 * the timed loop. Driven by bench_qcqp.py.
 */
#define _POSIX_C_SOURCE 199309L
#include <time.h>

#include "qcqp.h"

static double seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int NMPC_RT(time_qcqp)(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                       const NMPC_RT(qcqp_ellipsoid) *ellipsoid,
                       const NMPC_RT(qp_working_set) *warm_start, nmpc_rt_real lam_start,
                       int max_iterations, int max_multiplier_steps, nmpc_rt_real tolerance,
                       NMPC_RT(qcqp_result) *result, int repeats, double *durations)
{
    int k, status = 0;
    for (k = 0; k < repeats; ++k) {
        const double start = seconds();
        status = NMPC_RT(qcqp_solve)(ws, qp, ellipsoid, warm_start, lam_start, NMPC_RT_QP_INF,
                                     max_iterations, max_multiplier_steps,
                                     NMPC_RT_QCQP_UNLIMITED_WORK, tolerance, 0, result);
        durations[k] = seconds() - start;
    }
    return status;
}
