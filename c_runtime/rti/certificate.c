/*
 * certificate.c: a plan's nonlinear rollout and the test of (12b)-(12c) with no tolerance
 * (plan_check.check_plan), the cost (11) of a plan and of the suboptimal-MPC candidate (the
 * last certified plan shifted); see rti.h.
 */
#include "rti.h"


/* The cost (11) of a plan along its rollout ws->rollout:
   delta sum_{k<N} (||x_k - x_e||_Q^2 + ||u_k + d_hat||_R^2) + ||x_N - x_e||_P^2, by the
   model's kernels stage_cost and terminal_cost. */
static real plan_cost(const workspace *ws, const real plan[NZ], const real x_e[NXP])
{
    real e[NXP], v[NU], stage, stages = LIT(0.0), terminal;
    int k, i;
    for (k = 0; k < N; ++k) {
        const real *u = net_torque(ws, plan + NU * k, v); /* u + d_hat with the table */
        for (i = 0; i < NXP; ++i) {
            e[i] = ws->rollout[k][i] - x_e[i];
        }
        model_stage_cost(e, u, &stage);
        stages += stage;
    }
    for (i = 0; i < NXP; ++i) {
        e[i] = ws->rollout[N][i] - x_e[i];
    }
#ifdef NMPC_RTI_LAG /* of D(eta_d) e */
    {
        real M[NU * NU];
        model_terminal_map(x_e, M);
        model_terminal_cost(e, M, &terminal);
    }
#else
    model_terminal_cost(e, &terminal);
#endif
    return NMPC_CONFIG(SAMPLE_TIME) * stages + terminal;
}

/* Roll the plan through the nonlinear model from x (into ws->rollout) and test (12b)-(12c)
   with no tolerance. Returns 1 when certified; sets the terminal ratio, the cost (11) and
   whether the rollout keeps the angle and rate limits (terminal_ratio and cost may be NULL:
   not wanted, the cost is then not computed). */
NOINLINE int NMPC_RT(rti_check_plan)(workspace *ws, const real plan[NZ], const real x[NXP],
                                     const real x_e[NXP], real eps, real *terminal_ratio,
                                     real *cost, int *within_state_limits)
{
    real angle = LIT(0.0), rate = LIT(0.0), input_ratio = LIT(0.0);
    real omega[3], e[NXP];
    real angle_ratio, rate_ratio, measure, ratio;
    int k, i;
    copy(NXP, x, ws->rollout[0]);
    for (k = 0; k < N; ++k) {
        predict(ws, ws->rollout[k], plan + NU * k, ws->rollout[k + 1]);
    }
    for (k = 1; k <= N; ++k) {
        for (i = 0; i < 2; ++i) {
            const real a = ABS(ws->rollout[k][i]);
            angle = a > angle ? a : angle;
        }
        model_body_rates(ws->rollout[k], omega);
        for (i = 0; i < 2; ++i) {
            const real w = ABS(omega[i]);
            rate = w > rate ? w : rate;
        }
    }
    for (k = 0; k < N; ++k) {
        for (i = 0; i < NU; ++i) {
            const real v = ABS(plan[NU * k + i]) / DATA.u_max[i];
            input_ratio = v > input_ratio ? v : input_ratio;
        }
    }
    angle_ratio = angle / NMPC_CONFIG(ANGLE_MAX);
    rate_ratio = rate / NMPC_CONFIG(RATE_MAX);
    for (i = 0; i < NXP; ++i) {
        e[i] = ws->rollout[N][i] - x_e[i];
    }
#ifdef NMPC_RTI_LAG /* of D(eta_d) e */
    {
        real M[NU * NU];
        model_terminal_map(x_e, M);
        model_terminal_measure(e, M, &measure);
    }
#else
    model_terminal_measure(e, &measure);
#endif
    ratio = eps > LIT(0.0) ? measure / (eps * eps) : (real)INFINITY;
    if (terminal_ratio != 0) {
        *terminal_ratio = ratio;
    }
    if (cost != 0) {
        *cost = plan_cost(ws, plan, x_e);
    }
    *within_state_limits = angle_ratio <= LIT(1.0) && rate_ratio <= LIT(1.0);
    return angle_ratio <= LIT(1.0) && rate_ratio <= LIT(1.0) && input_ratio <= LIT(1.0) &&
           ratio <= LIT(1.0);
}

/* The cost (11) of the candidate: the last certified plan shifted, with u_CTC (for eta_d)
   appended at the end of its rollout from x; shift and rollout in one pass (ws->candidate,
   ws->rollout). */
NOINLINE real NMPC_RT(rti_candidate_cost)(workspace *ws, const real x[NXP], const real x_e[NXP],
                                          const real eta_d[3])
{
    int k;
    copy(NXP, x, ws->rollout[0]);
    for (k = 0; k < N; ++k) {
        if (k + 1 < N) {
            copy(NU, ws->certified_plan + NU * (k + 1), ws->candidate + NU * k);
        } else {
            saturated_ctc(ws, ws->rollout[k], eta_d, ws->candidate + NU * k);
        }
        predict(ws, ws->rollout[k], ws->candidate + NU * k, ws->rollout[k + 1]);
    }
    return plan_cost(ws, ws->candidate, x_e);
}

/* Is x within the angle and rate limits (4)? A certified plan's rollout keeps them; a state
   beyond them shows that the vehicle has left the plan's prediction (docs/method.md §9). */
int NMPC_RT(rti_within_state_limits)(const real x[NXP])
{
    real omega[3];
    model_body_rates(x, omega);
    return ABS(x[0]) <= NMPC_CONFIG(ANGLE_MAX) && ABS(x[1]) <= NMPC_CONFIG(ANGLE_MAX) &&
           ABS(omega[0]) <= NMPC_CONFIG(RATE_MAX) && ABS(omega[1]) <= NMPC_CONFIG(RATE_MAX);
}

/* Is there a certified plan (shifted every sample since) for this set point? */
int NMPC_RT(rti_certified_for)(const workspace *ws, const real eta_d[3])
{
    return ws->has_certified && ws->certified_eta_d[0] == eta_d[0] &&
           ws->certified_eta_d[1] == eta_d[1] && ws->certified_eta_d[2] == eta_d[2];
}
