/*
 * nlp_solve.c: one solve of the NLP (11)-(12) by Ipopt from the warm start, and the check
 * that certifies its plan (python_ipopt.py, step 2): Ipopt converged and the nonlinear
 * rollout of the clipped torques from x keeps every bound of (12b)-(12c) within
 * <NAME>_CERTIFY_TOL of it.
 */
#include "nmpc_ipopt.h"

/* Ipopt's converged returns, python_ipopt.CONVERGED. */
static int converged(enum ApplicationReturnStatus status)
{
    return status == Solve_Succeeded || status == Solved_To_Acceptable_Level;
}

/* The largest margin of the solution's rollout; NaN if a margin is NaN. */
static real largest_margin(const real margins[NMARGINS])
{
    real largest = margins[0];
    int i;
    for (i = 1; i < NMARGINS; ++i) {
        largest = fmax(largest, margins[i]);
    }
    return all_finite(NMARGINS, margins) ? largest : (real)NAN;
}

int NMPC_API(nlp_solve)(workspace *ws, const real x[NX], real *max_margin, int *ipopt_status)
{
    enum ApplicationReturnStatus status;
    NMPC_CALL(plan_pack)(&ws->casadi, ws->guess_u, ws->guess_x, ws->w);
    NMPC_API(warm_start_multipliers)(ws);
    ws->iterations = 0;
    status = IpoptSolve((IpoptProblem)ws->problem, ws->w, 0, &ws->objective, ws->lam_g,
                        ws->z_l, ws->z_u, ws);
    *ipopt_status = (int)status;
    NMPC_CALL(plan_unpack)(&ws->casadi, ws->w, x, ws->solution_u,
                           ws->solution_x);
    clip(ws->solution_u, N);
    if (!converged(status)) {
        return 0;
    }
    NMPC_CALL(plan_margins)(&ws->casadi, x, ws->p + NX, ws->p + NX + 3, ws->solution_u,
                            ws->margins);
    *max_margin = largest_margin(ws->margins);
    /* A NaN fails the comparison. */
    return *max_margin <= NMPC_CONFIG(CERTIFY_TOL);
}
