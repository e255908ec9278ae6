/*
 * warm_start.c: where each solve starts (python_ipopt.py, step 1). The primal guess is the
 * last plan shifted by one sample with the saturated u_CTC(x_N) appended, or the saturated
 * CTC rollout from x when there is no plan; the multipliers are the last converged solve's,
 * shifted the same way, or zero. With Ipopt's warm-start options (<name>_internal.h) this
 * takes about 4 iterations per step instead of 10 on the `paper` scenario.
 */
#include "nmpc_ipopt.h"

void NMPC_API(warm_start_guess)(workspace *ws, const real x[NX], const real eta_d[3])
{
    if (ws->has_plan) {
        NMPC_CALL(plan_shift)(&ws->casadi, ws->plan_u, ws->plan_x, eta_d,
                              ws->guess_u, ws->guess_x);
    } else {
        NMPC_CALL(plan_ctc)(&ws->casadi, x, eta_d, ws->guess_u, ws->guess_x);
    }
}

/* Multipliers one stage earlier, like the plan; the last stage (and the terminal
   constraint's multiplier, the last of g) keep their own (python_ipopt.shift_multipliers). */
static void shift_multipliers(workspace *ws)
{
    int i;
    for (i = 0; i < NG - 1 - STAGE_G; ++i) {
        ws->lam_g[i] = ws->lam_g[i + STAGE_G];
    }
    for (i = 0; i < NW - STAGE_W; ++i) {
        ws->z_l[i] = ws->z_l[i + STAGE_W];
        ws->z_u[i] = ws->z_u[i + STAGE_W];
    }
}

void NMPC_API(warm_start_multipliers)(workspace *ws)
{
    if (ws->has_multipliers) {
        shift_multipliers(ws);
    } else {
        clear(ws->lam_g, NG);
        clear(ws->z_l, NW);
        clear(ws->z_u, NW);
    }
}
