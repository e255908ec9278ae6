/*
 * api.c: the public functions of <name>.h. <name>_workspace is an opaque, sized storage
 * block; its layout, <name>_workspace_layout, is in <name>_internal.h.
 */
#include "nmpc_ipopt.h"

/* (nmpc_controller.h checks that the layout fits the public block.) */
NMPC_CHECK(sizeof(ip_number) == sizeof(real), ipopt_number_is_double);
NMPC_CHECK(sizeof(ip_index) == sizeof(int), ipopt_index_is_int);

int NMPC_API(init)(NMPC_API(workspace) *storage)
{
    workspace *ws = layout_of(storage);
    if (ws == 0) {
        return NMPC_CONFIG(STATUS_NULL_POINTER);
    }
    if (ws->initialized != NMPC_CONFIG(INITIALIZED_MARK) || ws->problem == 0) {
        ws->initialized = 0;
        ws->problem = NMPC_API(nlp_create)();
        if (ws->problem == 0) {
            return NMPC_CONFIG(STATUS_IPOPT_SETUP_FAILED);
        }
    }
    ws->has_plan = 0;
    ws->has_multipliers = 0;
    clear(ws->plan_u, N * NU);
    clear(ws->plan_x, (N + 1) * NX);
    clear(ws->plan_eta_d, 3);
    ws->iterations = 0;
    clear(ws->in_flight, NU);
    ws->initialized = NMPC_CONFIG(INITIALIZED_MARK);
    return 0;
}

void NMPC_API(free)(NMPC_API(workspace) *storage)
{
    workspace *ws = layout_of(storage);
    if (ws == 0) {
        return;
    }
    if (ws->initialized == NMPC_CONFIG(INITIALIZED_MARK) && ws->problem != 0) {
        FreeIpoptProblem((IpoptProblem)ws->problem);
    }
    ws->problem = 0;
    ws->initialized = 0;
}

int NMPC_API(step)(NMPC_API(workspace) *storage, const real x[NX], const real eta_d[3],
                   real u[NU], step_info *info)
{
    workspace *ws = layout_of(storage);
    const int status = NMPC_API(check_inputs)(ws, x, eta_d, u);
    real heading[3]; /* eta_d, its yaw the heading nearest the measured one: the short way */
    if (status != 0) {
        return NMPC_API(refuse)(status, u, info);
    }
    copy(heading, eta_d, 3);
    heading[2] = nearest_heading(eta_d[2], x[2]);
#if NMPC_CONFIG(INPUT_DELAY_STEPS)
    {
        /* The torque computed now takes effect one sample later: plan from the state then,
           predicted with the torque in flight (zero before the first one). */
        real x_then[NX];
        int result;
        NMPC_CALL(predict)(&ws->casadi, x, ws->in_flight, x_then);
        result = NMPC_API(sample)(ws, x_then, heading, u, info);
        copy(ws->in_flight, u, NU);
        return result;
    }
#else
    return NMPC_API(sample)(ws, x, heading, u, info);
#endif
}

const char *NMPC_API(status_message)(int status)
{
    return status_message(status);
}

void NMPC_API(eta_dot_from_body_rates)(const real eta[3], const real omega[3],
                                       real eta_dot[3])
{
    const real *arg[NMPC_API(eta_dot_from_rates_SZ_ARG)];
    real *res[NMPC_API(eta_dot_from_rates_SZ_RES)];
    int iw[NMPC_API(eta_dot_from_rates_SZ_IW) + 1];
    real work[NMPC_API(eta_dot_from_rates_SZ_W) + 1];
    if (eta == 0 || omega == 0 || eta_dot == 0) {
        return;
    }
    arg[0] = eta;
    arg[1] = omega;
    res[0] = eta_dot;
    NMPC_API(eta_dot_from_rates)(arg, res, iw, work, 0);
}
