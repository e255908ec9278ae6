/*
 * input_checks.c: the arguments <name>_step refuses, with the codes and in the order of the
 * RTI controller (statuses.py), and the refusal itself: u = 0, *info says why, the
 * workspace is not touched.
 */
#include "nmpc_ipopt.h"

int NMPC_API(check_inputs)(const workspace *ws, const real x[NX], const real eta_d[3],
                           const real u[NU])
{
    if (ws == 0) {
        return NMPC_CONFIG(STATUS_NULL_POINTER);
    }
    if (ws->initialized != INITIALIZED || ws->problem == 0) {
        return NMPC_CONFIG(STATUS_NOT_INITIALIZED);
    }
    return check_arguments(x, eta_d, u); /* nmpc_controller.h, as the RTI controller's */
}

int NMPC_API(refuse)(int status, real u[NU], step_info *info)
{
    if (u != 0) {
        clear(u, NU);
    }
    report(info, status, 0, 0, NMPC_CONFIG(IPOPT_NOT_SOLVED), (real)NAN, (real)NAN,
           (real)NAN);
    return status;
}
