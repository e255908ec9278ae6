/*
 * input_checks.c: the arguments <name>_step refuses, with the codes and in the order of the
 * RTI controller (statuses.py), and the refusal itself: u = 0, *info says why, the
 * workspace is not touched.
 */
#include "nmpc_ipopt.h"

int NMPC_API(check_inputs)(const workspace *ws, const real x[NX], const real eta_d[3],
                           const real u[NU])
{
    int i;
    if (ws == 0) {
        return NMPC_CONFIG(STATUS_NULL_POINTER);
    }
    if (ws->initialized != NMPC_CONFIG(INITIALIZED_MARK) || ws->problem == 0) {
        return NMPC_CONFIG(STATUS_NOT_INITIALIZED);
    }
    if (x == 0 || eta_d == 0 || u == 0) {
        return NMPC_CONFIG(STATUS_NULL_POINTER);
    }
    if (!all_finite(x, NX)) {
        return NMPC_CONFIG(STATUS_NON_FINITE_STATE);
    }
    if (!all_finite(eta_d, 3)) {
        return NMPC_CONFIG(STATUS_NON_FINITE_SETPOINT);
    }
    /* (33) needs |phi_d|, |theta_d| < phi_max: on or beyond it, no terminal set exists. */
    if (!(fabs(eta_d[0]) < NMPC_CONFIG(ANGLE_MAX)) || !(fabs(eta_d[1]) < NMPC_CONFIG(ANGLE_MAX))) {
        return NMPC_CONFIG(STATUS_SETPOINT_OUT_OF_RANGE);
    }
    for (i = 3; i < NX; ++i) {
        if (!(fabs(x[i]) < NMPC_CONFIG(RATE_INPUT_MAX))) {
            return NMPC_CONFIG(STATUS_ABSURD_RATE);
        }
    }
    return 0;
}

int NMPC_API(refuse)(int status, real u[NU], step_info *info)
{
    if (u != 0) {
        clear(u, NU);
    }
    if (info != 0) {
        info->status = status;
        info->nlp_iterations = 0;
        info->nlp_solves = 0;
        info->ipopt_status = NMPC_CONFIG(IPOPT_NOT_SOLVED);
        info->eps = (real)NAN;
        info->cost = (real)NAN;
        info->max_margin = (real)NAN;
    }
    return status;
}
