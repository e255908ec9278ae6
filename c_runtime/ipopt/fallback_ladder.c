/*
 * fallback_ladder.c: one sample on checked inputs (python_ipopt.py, steps 1-3). eps of
 * (33), the warm start, the solve; then the ladder: the certified plan (status CERTIFIED);
 * else the last plan shifted while the set point is unchanged (FALLBACK_SHIFTED); else the
 * saturated CTC law (FALLBACK_LAW). |u_i| <= u_max_i always, and u is never NaN.
 */
#include "nmpc_ipopt.h"

static int same_set_point(const real a[3], const real b[3])
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/* Which rung applies; the plan it applies is left in ws->plan_u, or in ws->guess_u for the
   CTC law. */
static int ladder(workspace *ws, const real x[NX], const real eta_d[3], int certified)
{
    if (certified) {
        copy(ws->plan_u, ws->solution_u, N * NU);
        NMPC_CALL(plan_rollout)(&ws->casadi, x, ws->plan_u, ws->plan_x);
        ws->has_plan = 1;
        return NMPC_CONFIG(STATUS_CERTIFIED);
    }
    if (ws->has_plan && same_set_point(eta_d, ws->plan_eta_d)) {
        copy(ws->plan_u, ws->guess_u, N * NU);
        copy(ws->plan_x, ws->guess_x, (N + 1) * NX);
        return NMPC_CONFIG(STATUS_FALLBACK_SHIFTED);
    }
    NMPC_CALL(plan_ctc)(&ws->casadi, x, eta_d, ws->guess_u, ws->guess_x);
    ws->has_plan = 0;
    return NMPC_CONFIG(STATUS_FALLBACK_LAW);
}

int NMPC_API(sample)(workspace *ws, const real x[NX], const real eta_d[3], real u[NU],
                     step_info *info)
{
    const real *applied;
    real eps, cost, max_margin = (real)NAN;
    int status, certified = 0, solves = 0, ipopt_status = NMPC_CONFIG(IPOPT_NOT_SOLVED);
    NMPC_CALL(terminal_radius)(&ws->casadi, eta_d, &eps);
    NMPC_API(warm_start_guess)(ws, x, eta_d);
    ws->iterations = 0;
    if (eps > 0.0) { /* else the terminal set is empty: nothing to solve */
        copy(ws->p, x, NX);
        copy(ws->p + NX, eta_d, 3);
        ws->p[NX + 3] = eps;
        certified = NMPC_API(nlp_solve)(ws, x, &max_margin, &ipopt_status);
        solves = 1;
    }
    ws->has_multipliers = certified;
    status = ladder(ws, x, eta_d, certified);
    applied = ws->has_plan ? ws->plan_u : ws->guess_u;
    if (ws->has_plan) {
        copy(ws->plan_eta_d, eta_d, 3);
    }
    copy(u, applied, NU);
    clip(u, 1);
    NMPC_CALL(plan_cost)(&ws->casadi, x, eta_d, applied, &cost);
    report(info, status, ws->iterations, solves, ipopt_status, eps, cost, max_margin);
    return status;
}
