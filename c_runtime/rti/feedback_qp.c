/*
 * feedback_qp.c: the parts of the QP that depend on the measurement and the set point
 * (rti_subproblem.feedback_qp), the hard and the relaxed subproblems (rti.h), and their
 * solution by the QCQP of c_runtime/qp/ (qcqp.h); see rti.h and condensing.c.
 *
 * The gradient: rho_N = W_N (c_N - x_e), rho_k = W_k (c_k - x_e) + A_k' rho_{k+1},
 * g_i = 2 Bu_i' rho_{i+1}, with c_k = x_bar_k + d_k, d_0 = x - x_lin,
 * d_{k+1} = A_k d_k - Bu_k z_bar_k (that is, x_bar_k - G_k z_bar + E_k (x - x_lin)).
 * With a [disturbance] table, z_bar is shifted by U^-1 (d_hat - d_lin) (the estimate moved
 * since the linearization) and g_i gains 2 U R d_hat (the stage cost on u + d_hat).
 * The products are the model's kernels affine_step, terminal_gradient, gradient_step and
 * input_gradient (stage_functions.condensing_kernels).
 */
#include "rti.h"

/* Lq <- Lq / radius once per linearization: linearize leaves S_factor_T G_N there (resumed:
   the sample before divided it, for the same set point). */
NOINLINE void NMPC_RT(rti_feedback_qp)(workspace *ws, const real x[NXP], const real x_e[NXP],
                                       real eps, int resumed)
{
    const real tight = NMPC_CONFIG(STATE_TIGHTENING);
    real d[NXP], next[NXP], e[NXP], rho[NXP], t[NXP], w[NU];
    real z_shift[NU] = {0};
    real radius;
    int k, i, j;
#ifdef NMPC_RTI_DISTURBANCE
    for (j = 0; j < NU; ++j) {
        z_shift[j] = (ws->disturbance[j] - ws->disturbance_lin[j]) / DATA.u_max[j];
    }
#endif
    /* The affine parts c_k of x_k(z) = c_k + G_k z. */
    for (i = 0; i < NXP; ++i) {
        d[i] = x[i] - ws->x_lin[i];
    }
    for (k = 0; k <= N; ++k) {
        for (i = 0; i < NXP; ++i) {
            ws->c[k][i] = ws->x_bar[k][i] + d[i];
        }
        if (k == N) {
            break;
        }
        for (j = 0; j < NU; ++j) {
            w[j] = ws->z_bar[NU * k + j] - z_shift[j];
        }
        model_affine_step(ws->dynamics_A[k], ws->input_B[k], d, w, next);
        copy(NXP, next, d);
    }
    /* g_i = 2 Bu_i' rho_{i+1}, rho backward from rho_N = (P/delta)(c_N - x_e). */
    for (i = 0; i < NXP; ++i) {
        e[i] = ws->c[N][i] - x_e[i];
    }
#ifdef NMPC_RTI_LAG /* rho_N = D'(P/delta) D e, and e <- D e for cq below */
    model_terminal_gradient(e, ws->terminal_map, rho);
    terminal_coordinates(ws->terminal_map, e);
#else
    model_terminal_gradient(e, rho);
#endif
    for (k = N - 1; k >= 0; --k) {
        model_input_gradient(ws->input_B[k], rho, ws->qp_g + NU * k);
        if (k == 0) {
            break;
        }
        for (i = 0; i < NXP; ++i) {
            t[i] = ws->c[k][i] - x_e[i];
        }
        model_gradient_step(ws->dynamics_A[k], rho, t, next);
        copy(NXP, next, rho);
    }

#ifdef NMPC_RTI_DISTURBANCE
    for (j = 0; j < NU; ++j) { /* + 2 U R d_hat on every stage */
        real s = LIT(0.0);
        for (i = 0; i < NU; ++i) {
            s += DATA.weight_R[j * NU + i] * ws->disturbance[i];
        }
        s = LIT(2.0) * DATA.u_max[j] * s;
        for (k = 0; k < N; ++k) {
            ws->qp_g[NU * k + j] += s;
        }
    }
#endif
    for (k = 1; k <= N; ++k) {
        const int r = ROWS_PER_STAGE * (k - 1);
        for (i = 0; i < 2; ++i) {
            real offset = ws->c[k][i] / NMPC_CONFIG(ANGLE_MAX);
#ifdef NMPC_RTI_LAG
            if (k == N) { /* the stopping point through the lag (subproblem.stop_row) */
                const real v = ws->x_bar[N][3 + i];
                offset = (ws->c[N][i] + stop_lead(ws->x_bar[N], i) * ws->c[N][3 + i] -
                          v * ABS(v) / (LIT(2.0) * DATA.stop_braking[i])) / NMPC_CONFIG(ANGLE_MAX);
            }
#endif
            ws->lbA[r + i] = -tight - offset;
            ws->ubA[r + i] = tight - offset;
        }
        for (i = 0; i < 2; ++i) {
            real v = LIT(0.0);
            real offset;
            for (j = 0; j < NXP; ++j) {
                v += ws->omega_jac[k][i * NXP + j] * (ws->c[k][j] - ws->x_bar[k][j]);
            }
            offset = (ws->omega_bar[k][i] + v) / NMPC_CONFIG(RATE_MAX);
            ws->lbA[r + 2 + i] = -tight - offset;
            ws->ubA[r + 2 + i] = tight - offset;
        }
    }

    /* The terminal set (30), scaled by its tightened radius: ||Lq z + cq||^2 <= 1. */
    radius = eps * NMPC_CONFIG(TERMINAL_RADIUS_FACTOR);
    for (i = 0; i < NELLIPSOID; ++i) {
        real s = LIT(0.0);
        for (j = 0; j < NZ && !resumed; ++j) {
            ws->Lq[i][j] = ws->Lq[i][j] / radius;
#ifdef NMPC_RTI_LAG
            ws->Lq_w[i][j] = ws->Lq_w[i][j] / radius;
#endif
        }
        for (k = 0; k < NXP; ++k) {
            s += DATA.terminal_factor_T[i * NXP + k] * e[k];
        }
        ws->cq[i] = s / radius;
    }
}

/* The exact-penalty subproblem (rti_subproblem.soft_qcqp) from the hard one, in the same
   storage: [z; s] with one slack s for the state rows; row i, of stage k, becomes rows 2i
   (A_i z - w_k s <= ubA_i, the hard row itself) and 2i + 1 (A_i z + w_k s >= lbA_i), with
   w_k = STATE_SLACK_WEIGHTS[k - 1]. The slack's entries of qp_H (with the lag qp_H_w), qp_g,
   qp_A, Lq, lb and ub are constant (set by init). */
static void soft_subproblem(workspace *ws)
{
    int i;
    for (i = 0; i < NROWS; ++i) {
        copy(NZ, ws->qp_A[2 * i], ws->qp_A[2 * i + 1]);
        ws->soft_lbA[2 * i] = -NMPC_RT_QP_INF;
        ws->soft_ubA[2 * i] = ws->ubA[i];
        ws->soft_lbA[2 * i + 1] = ws->lbA[i];
        ws->soft_ubA[2 * i + 1] = NMPC_RT_QP_INF;
    }
}

/* The warm start of STATE_SOFT (subproblem.soft_working_set): the working set where the
   relaxed search stopped (s->result, in the hard QP's numbering) in the exact-penalty QP's,
   row i on its upper side as row 2i, on its lower side as 2i + 1, the bounds on z as they
   were, then the slack's bound s >= 0. With s = 0 these are the same constraints: the
   exact-penalty QP starts where that search stopped instead of from its unconstrained
   minimizer, where the slack's optimum violates every row (docs/method.md §8.10). */
static void soft_warm_start(solver_state *s)
{
    const NMPC_RT(qp_working_set) *stopped = &s->result.qp.active;
    int k;
    for (k = 0; k < stopped->size; ++k) {
        const int c = stopped->constraint[k];
        s->warm_start.constraint[k] =
            c < NROWS ? 2 * c + (stopped->side[k] == NMPC_RT_QP_LOWER) : SOFT_ROWS + c - NROWS;
        s->warm_start.side[k] = stopped->side[k];
    }
    s->warm_start.constraint[k] = SOFT_ROWS + NZ;
    s->warm_start.side[k] = NMPC_RT_QP_LOWER;
    s->warm_start.size = k + 1;
}

/* The QCQP of this subproblem at a relaxation level (rti.h): HARD, warm-started from ws's
   working set and multiplier; TERMINAL_SOFT, the same QP and warm start with the ellipsoid
   multiplier capped at the terminal penalty; STATE_SOFT, the exact-penalty QP in [z; s],
   warm-started where the relaxed search stopped (soft_warm_start), its multiplier search
   starting at the same cap (with the state rows infeasible, the terminal set is nearly
   always out of reach too: the QP at the cap is then the solution, PENALIZED). At most
   max_iterations active-set iterations, max_multiplier_steps multiplier steps and max_work
   work units (what is left of the step's budget). A TERMINAL_SOFT level right after the
   HARD one (start_level HARD) that has no multiplier step left is the hard search's first QP
   again: qcqp_relaxed_after_hard gives its result without the solve (bit for bit the same;
   python-rti solves it). resume (not for STATE_SOFT, which ignores it): the QCQP resumes the
   last sample's stopped one on the same linearization (qcqp.h). */
NOINLINE int NMPC_RT(rti_solve_subproblem)(workspace *ws, int level, int max_iterations,
                                           int max_multiplier_steps, int max_work, int resume)
{
    solver_state *s = solver(ws);
    NMPC_RT(qp_problem) qp;
    NMPC_RT(qcqp_ellipsoid) ellipsoid;
    NMPC_RT(qcqp_limits) limits;
    int k;
    limits.lam_max = level == HARD ? NMPC_RT_QP_INF : NMPC_CONFIG(TERMINAL_PENALTY);
    limits.max_iterations = max_iterations;
    limits.max_multiplier_steps = max_multiplier_steps;
    limits.max_work = max_work;
    limits.tolerance = NMPC_CONFIG(QCQP_TOLERANCE);
#ifdef NMPC_RTI_LAG /* H in z is not read with the change of variables below (qp.h) */
    qp.H = 0;
#else
    qp.H = &ws->qp_H[0][0];
#endif
    qp.ldh = SOFT_NZ;
    qp.g = ws->qp_g;
    qp.A = &ws->qp_A[0][0];
    qp.lb = ws->lb;
    qp.ub = ws->ub;
    ellipsoid.p = NELLIPSOID;
    ellipsoid.Lq = &ws->Lq[0][0];
    ellipsoid.ldl = SOFT_NZ;
#ifdef NMPC_RTI_LAG /* the Hessian factored in the applied torques (condensing.c) */
    qp.T = DATA.basis;
    qp.H_w = &ws->qp_H_w[0][0];
    qp.ldt = SOFT_NZ;
    ellipsoid.Lq_w = &ws->Lq_w[0][0];
#else
    qp.T = 0;
    qp.H_w = 0;
    qp.ldt = 0;
    ellipsoid.Lq_w = 0;
#endif
    ellipsoid.cq = ws->cq;
    ellipsoid.r2 = LIT(1.0);
    if (level == STATE_SOFT) {
        soft_subproblem(ws);
        qp.n = SOFT_NZ;
        qp.m = SOFT_ROWS;
        qp.lda = SOFT_NZ;
        qp.row_end = 0; /* the slack is the last column of every row */
        qp.lbA = ws->soft_lbA;
        qp.ubA = ws->soft_ubA;
        soft_warm_start(s);
        return NMPC_RT(qcqp_solve)(&s->qcqp, &qp, &ellipsoid, &s->warm_start,
                                   NMPC_CONFIG(TERMINAL_PENALTY), &limits, 0, &s->result);
    }
    qp.n = NZ;
    qp.m = NROWS;
    qp.lda = 2 * SOFT_NZ;
    /* The hard QP's rows of stage k are zero on the torques from stage k on (condensing.c):
       the QP skips those columns (qp.h row_end), with bit-identical results. */
    qp.row_end = DATA.qp_row_end;
    qp.lbA = ws->lbA;
    qp.ubA = ws->ubA;
    if (level == TERMINAL_SOFT && ws->start_level == HARD &&
        NMPC_RT(qcqp_relaxed_after_hard)(&s->qcqp, &qp, &ellipsoid, &limits, &s->result)) {
        return s->result.status;
    }
    s->warm_start.size = ws->active_size;
    for (k = 0; k < ws->active_size; ++k) {
        s->warm_start.constraint[k] = ws->active_constraint[k];
        s->warm_start.side[k] = ws->active_side[k];
    }
    return NMPC_RT(qcqp_solve)(&s->qcqp, &qp, &ellipsoid, &s->warm_start, ws->lam, &limits,
                               resume, &s->result);
}

/* A solved subproblem becomes the plan and, unless STATE_SOFT, the next warm start (the
   exact-penalty QP's working set does not fit the hard QP: the next one starts cold). */
void NMPC_RT(rti_accept_solution)(workspace *ws, int level)
{
    const NMPC_RT(qcqp_result) *result = &solver(ws)->result;
    int k;
    if (level == STATE_SOFT) {
        ws->active_size = 0;
        ws->lam = LIT(0.0);
    } else {
        ws->active_size = result->qp.active.size;
        for (k = 0; k < result->qp.active.size; ++k) {
            ws->active_constraint[k] = result->qp.active.constraint[k];
            ws->active_side[k] = result->qp.active.side[k];
        }
        ws->lam = result->lam;
        copy(NROWS, result->qp.y_rows, ws->y_rows);
        copy(NZ, result->qp.y_bounds, ws->y_bounds);
    }
    for (k = 0; k < NZ; ++k) {
        ws->plan[k] = clip(result->qp.z[k], LIT(1.0)) * DATA.u_max[k % NU];
    }
}
