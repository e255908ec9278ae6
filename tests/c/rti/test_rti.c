/*
 * Unit tests of the controller's C (c_runtime/rti/) without Python: the test controller "tc"
 * (tc.h, tc_config.h, tc_internal.h, hand-written) on the test model of tc_model_calls.h
 * (the linear Euler-angle double integrator, so that every quantity has a direct formula).
 * Built once per precision (TC_SINGLE_PRECISION) and once with TC_QP_MAX_ITERATIONS = 0
 * (no subproblem can be solved: the budget exit's rungs). Checked:
 *   condensing   H, the QP rows, S_factor_T G_N, g, the row bounds and the scaled terminal
 *                set against the sums over G_k formed directly (G_1 = [Bu 0],
 *                G_2 = [A Bu, Bu]);
 *   certificate  the terminal ratio, the cost (11) and the verdict of check_plan, and the
 *                candidate's cost, against rollouts x_{k+1} = A x_k + B u_k by hand;
 *   ladder       each rung: certified plan, shifted certified plan, uncertified plan,
 *                fallback law (with its torque); with no QP iterations, the last plan
 *                continued while it keeps the limits, else the law;
 *   fallback law closed loop of the test model under rung 3's law alone from a grid of its
 *                viable set: the angle and rate limits kept, torques finite and bounded;
 *   API          refusal of NULL, non-finite input, a workspace never initialized, a set
 *                point out of range and absurd rates (u zeroed, info set, the workspace's
 *                bytes untouched, the next valid call unaffected); prepare + feedback = step;
 *                the status messages;
 *   observer     (TC_DISTURBANCE) d_hat starts at zero, one step moves it by (1 - p) of a
 *                torque the model did not apply, the clamp, the reset of a non-finite value,
 *                and the terminal law u_CTC - d_hat.
 * Prints one line per failure and a summary; exits 1 on any failure.
 */
#include "rti.h"
#include "check.h"

#include <stdio.h>
#include <string.h>

/* Relative tolerance of a quantity computed two ways (recursions vs direct sums of a few
   dozen products of O(1) scaled numbers): 1000 eps (double 2e-13, float 1.2e-4). */
#define RTOL (LIT(1000.0) * NMPC_RT_MACHINE_EPS)


static int close_to(real a, real b, real scale)
{
    return ABS(a - b) <= RTOL * scale;
}

static const real u_max[NU] = TC_U_MAX;
static const real weight_Q[NX * NX] = TC_Q;
static const real weight_R[NU * NU] = TC_R;
static const real weight_P[NX * NX] = TC_P;

static tc_workspace storage, spare;

/* ---- direct formulas ------------------------------------------------------------------ */

/* G_k (NX x NZ, row-major) for k = 1, 2: G_1 = [Bu 0], G_2 = [A Bu, Bu]. */
static void sensitivities(real G[N + 1][NX * NZ])
{
    real A[NX * NX], Bu[NX * NU], ABu[NX * NU];
    int i, j;
    tc_model_matrices(A, Bu);
    tc_model_product(NX, NX, NU, A, 0, Bu, ABu);
    memset(G, 0, sizeof(real) * (N + 1) * NX * NZ);
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NU; ++j) {
            G[1][i * NZ + j] = Bu[i * NU + j];
            G[2][i * NZ + j] = ABu[i * NU + j];
            G[2][i * NZ + NU + j] = Bu[i * NU + j];
        }
    }
}

/* x' M y over n entries, M n x n. */
static real form(int n, const real *M, const real *x, const real *y)
{
    real s = 0;
    int i, j;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            s += x[i] * M[i * n + j] * y[j];
        }
    }
    return s;
}

/* x_{k+1} = A x_k + B u_k with B = Bu diag(u_max)^-1, from x over the plan. */
static void rollout(const real x[NX], const real plan[NZ], real states[N + 1][NX])
{
    real A[NX * NX], Bu[NX * NU];
    int k, i, j;
    tc_model_matrices(A, Bu);
    memcpy(states[0], x, sizeof(real) * NX);
    for (k = 0; k < N; ++k) {
        for (i = 0; i < NX; ++i) {
            real s = 0;
            for (j = 0; j < NX; ++j) {
                s += A[i * NX + j] * states[k][j];
            }
            for (j = 0; j < NU; ++j) {
                s += Bu[i * NU + j] / u_max[j] * plan[NU * k + j];
            }
            states[k + 1][i] = s;
        }
    }
}

/* The cost (11) of a plan along its rollout from x. */
static real cost_by_hand(const real x[NX], const real plan[NZ], const real x_e[NX])
{
    real states[N + 1][NX], e[NX], stages = 0;
    int k, i;
    rollout(x, plan, states);
    for (k = 0; k < N; ++k) {
        for (i = 0; i < NX; ++i) {
            e[i] = states[k][i] - x_e[i];
        }
        stages += form(NX, weight_Q, e, e) + form(NU, weight_R, plan + NU * k, plan + NU * k);
    }
    for (i = 0; i < NX; ++i) {
        e[i] = states[N][i] - x_e[i];
    }
    return TC_SAMPLE_TIME * stages + form(NX, weight_P, e, e);
}

static void set_point(const real eta_d[3], real x_e[NX])
{
    int i;
    for (i = 0; i < NX; ++i) {
        x_e[i] = i < 3 ? eta_d[i] : LIT(0.0);
    }
}

/* ---- condensing and the feedback QP ----------------------------------------------------- */

static void test_condensing(void)
{
    const char *t = "condensing";
    static const real weight_W[NX * NX] = TC_P_OVER_DELTA;
    static const real input_hessian[NU * NU] = TC_QP_INPUT_HESSIAN;
    const real x_lin[NX] = {LIT(0.02), LIT(-0.01), LIT(0.3), LIT(0.1), LIT(0.05), LIT(-0.2)};
    const real x[NX] = {LIT(0.025), LIT(-0.012), LIT(0.31), LIT(0.08), LIT(0.06), LIT(-0.1)};
    const real plan[NZ] = {LIT(0.01), LIT(-0.005), LIT(0.002), LIT(-0.015), LIT(0.0),
                           LIT(0.008)};
    const real eta_d[3] = {LIT(0.01), LIT(0.0), LIT(0.25)};
    const real eps = LIT(0.04);
    real G[N + 1][NX * NZ], c[N + 1][NX], x_e[NX], e[NX], H_scale = 0, g_scale = 0;
    real radius = eps * TC_TERMINAL_RADIUS_FACTOR;
    workspace *ws = layout_of(&storage);
    int i, j, k, a;
    check(tc_init(&storage) == 0, t, "init", 0);
    memcpy(ws->plan, plan, sizeof plan);
    NMPC_RT(rti_linearize)(ws, x_lin, N, eta_d); /* N: the plan is kept */
    sensitivities(G);
    /* H = 2 [G_1'Q G_1 + G_2'(P/delta) G_2] + blkdiag(2 U R U), lower triangle */
    for (i = 0; i < NZ; ++i) {
        for (j = 0; j <= i; ++j) {
            real h = 0;
            for (a = 0; a < NX; ++a) {
                int b;
                for (b = 0; b < NX; ++b) {
                    h += G[1][a * NZ + i] * weight_Q[a * NX + b] * G[1][b * NZ + j] +
                         G[2][a * NZ + i] * weight_W[a * NX + b] * G[2][b * NZ + j];
                }
            }
            h *= LIT(2.0);
            if (i / NU == j / NU) {
                h += input_hessian[(i % NU) * NU + j % NU];
            }
            H_scale = ABS(h) > H_scale ? ABS(h) : H_scale;
            /* relative, with a floor of 1e-3 (the entries of H are 1e-6 .. 1) */
            check(close_to(ws->qp_H[i][j], h, ABS(h) + LIT(1e-3)), t, "H",
                  (double)(ws->qp_H[i][j] - h));
        }
    }
    check(H_scale > LIT(0.0), t, "H is not zero", (double)H_scale);
    /* the rows of stage k: phi, theta over ANGLE_MAX, omega_x, omega_y over RATE_MAX, of G_k */
    for (k = 1; k <= N; ++k) {
        for (j = 0; j < NZ; ++j) {
            const real expected[ROWS_PER_STAGE] = {
                G[k][0 * NZ + j] / TC_ANGLE_MAX, G[k][1 * NZ + j] / TC_ANGLE_MAX,
                G[k][3 * NZ + j] / TC_RATE_MAX, G[k][4 * NZ + j] / TC_RATE_MAX};
            for (a = 0; a < ROWS_PER_STAGE; ++a) {
                const real *row = ws->qp_A[2 * (ROWS_PER_STAGE * (k - 1) + a)];
                check(close_to(row[j], expected[a], ABS(expected[a]) + LIT(1e-6)), t, "row",
                      (double)(row[j] - expected[a]));
            }
        }
    }
    /* the hard QP's row extents (QP_ROW_END, qp.h row_end): exact zeros from there on */
    {
        static const int row_end[NROWS] = TC_QP_ROW_END;
        for (i = 0; i < NROWS; ++i) {
            for (j = row_end[i]; j < NZ; ++j) {
                check(ws->qp_A[2 * i][j] == LIT(0.0), t, "row zero beyond its extent",
                      (double)ws->qp_A[2 * i][j]);
            }
        }
    }
    /* the terminal set before feedback_qp: S_factor_T G_N (here S = I) */
    for (i = 0; i < NELLIPSOID; ++i) {
        for (j = 0; j < NZ; ++j) {
            check(close_to(ws->Lq[i][j], G[N][i * NZ + j], ABS(G[N][i * NZ + j])), t,
                  "S_factor_T G_N", (double)(ws->Lq[i][j] - G[N][i * NZ + j]));
        }
    }
    /* The measured x: c_k = A^k x for the linear model (the plan's part is in G_k z). */
    set_point(eta_d, x_e);
    {
        const real zero[NZ] = {0};
        rollout(x, zero, c);
    }
    NMPC_RT(rti_feedback_qp)(ws, x, x_e, eps, 0);
    for (j = 0; j < NZ; ++j) { /* g = 2 [G_1'Q (c_1 - x_e) + G_2'(P/delta)(c_2 - x_e)] */
        real g = 0, e1[NX], e2[NX];
        for (a = 0; a < NX; ++a) {
            e1[a] = c[1][a] - x_e[a];
            e2[a] = c[2][a] - x_e[a];
        }
        for (a = 0; a < NX; ++a) {
            int b;
            for (b = 0; b < NX; ++b) {
                g += G[1][a * NZ + j] * weight_Q[a * NX + b] * e1[b] +
                     G[2][a * NZ + j] * weight_W[a * NX + b] * e2[b];
            }
        }
        g *= LIT(2.0);
        g_scale = ABS(g) > g_scale ? ABS(g) : g_scale;
        check(close_to(ws->qp_g[j], g, ABS(g) + LIT(1e-3)), t, "g", (double)(ws->qp_g[j] - g));
    }
    check(g_scale > LIT(0.0), t, "g is not zero", (double)g_scale);
    for (k = 1; k <= N; ++k) {
        const real offsets[ROWS_PER_STAGE] = {c[k][0] / TC_ANGLE_MAX, c[k][1] / TC_ANGLE_MAX,
                                              c[k][3] / TC_RATE_MAX, c[k][4] / TC_RATE_MAX};
        for (a = 0; a < ROWS_PER_STAGE; ++a) {
            const int r = ROWS_PER_STAGE * (k - 1) + a;
            check(close_to(ws->lbA[r], -TC_STATE_TIGHTENING - offsets[a], LIT(1.0)), t, "lbA",
                  (double)(ws->lbA[r] + TC_STATE_TIGHTENING + offsets[a]));
            check(close_to(ws->ubA[r], TC_STATE_TIGHTENING - offsets[a], LIT(1.0)), t, "ubA",
                  (double)(ws->ubA[r] - TC_STATE_TIGHTENING + offsets[a]));
        }
    }
    for (i = 0; i < NX; ++i) {
        e[i] = c[N][i] - x_e[i];
    }
    for (i = 0; i < NELLIPSOID; ++i) { /* ||Lq z + cq|| <= 1: S_factor_T (x_N - x_e) / radius */
        check(close_to(ws->cq[i], e[i] / radius, ABS(e[i] / radius) + LIT(1e-6)), t, "cq",
              (double)(ws->cq[i] - e[i] / radius));
        for (j = 0; j < NZ; ++j) {
            const real expected = G[N][i * NZ + j] / radius;
            check(close_to(ws->Lq[i][j], expected, ABS(expected)), t, "Lq / radius",
                  (double)(ws->Lq[i][j] - expected));
        }
    }
}

/* ---- the certificate ---------------------------------------------------------------------- */

static void test_certificate(void)
{
    const char *t = "certificate";
    const real x[NX] = {LIT(0.03), LIT(-0.02), LIT(0.1), LIT(0.2), LIT(-0.1), LIT(0.05)};
    const real eta_d[3] = {LIT(0.0), LIT(0.01), LIT(0.1)};
    const real plan[NZ] = {LIT(-0.01), LIT(0.004), LIT(-0.002), LIT(-0.012), LIT(0.006),
                           LIT(0.001)};
    real x_e[NX], states[N + 1][NX], e[NX], ratio, cost, expected;
    workspace *ws = layout_of(&storage);
    int i, k, verdict, within;
    check(tc_init(&storage) == 0, t, "init", 0);
    set_point(eta_d, x_e);
    verdict = NMPC_RT(rti_check_plan)(ws, plan, x, x_e, LIT(0.9), &ratio, &cost, &within);
    rollout(x, plan, states);
    for (i = 0; i < NX; ++i) {
        e[i] = states[N][i] - x_e[i];
    }
    /* S = I: (x_N - x_e)'(x_N - x_e) / eps^2 */
    expected = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3] + e[4] * e[4] +
                e[5] * e[5]) / (LIT(0.9) * LIT(0.9));
    check(close_to(ratio, expected, expected), t, "terminal ratio", (double)(ratio - expected));
    check(ratio < LIT(1.0), t, "the terminal ratio of this plan is below 1", (double)ratio);
    expected = cost_by_hand(x, plan, x_e);
    check(close_to(cost, expected, expected), t, "cost (11)", (double)(cost - expected));
    for (k = 0; k <= N; ++k) {
        for (i = 0; i < NX; ++i) {
            check(close_to(ws->rollout[k][i], states[k][i], LIT(1.0)), t, "rollout",
                  (double)(ws->rollout[k][i] - states[k][i]));
        }
    }
    check(verdict == 1 && within == 1, t, "a plan within every bound is certified", verdict);
    /* one bound broken at a time */
    {
        real steep[NX], big[NZ];
        memcpy(steep, x, sizeof x);
        steep[0] = LIT(0.098);
        steep[3] = LIT(1.0); /* phi_1 ~ 0.108 > ANGLE_MAX */
        check(NMPC_RT(rti_check_plan)(ws, plan, steep, x_e, LIT(0.9), &ratio, &cost,
                                      &within) == 0, t,
              "an angle beyond the bound is not certified", (double)ws->rollout[1][0]);
        check(within == 0, t, "an angle beyond the bound leaves the state limits", within);
        memcpy(steep, x, sizeof x);
        steep[4] = LIT(0.999); /* omega_y reaches 1.0 after a positive torque */
        memcpy(big, plan, sizeof plan);
        big[1] = LIT(0.02);
        check(NMPC_RT(rti_check_plan)(ws, big, steep, x_e, LIT(0.9), &ratio, &cost,
                                      &within) == 0, t,
              "a rate beyond the bound is not certified", (double)ws->rollout[1][4]);
        check(within == 0, t, "a rate beyond the bound leaves the state limits", within);
        memcpy(big, plan, sizeof plan);
        big[5] = LIT(1.01) * u_max[2];
        check(NMPC_RT(rti_check_plan)(ws, big, x, x_e, LIT(0.9), &ratio, &cost,
                                      &within) == 0, t,
              "a torque beyond its bound is not certified", (double)big[5]);
        check(within == 1, t, "a torque beyond its bound keeps the state limits", within);
        check(NMPC_RT(rti_check_plan)(ws, plan, x, x_e, LIT(1e-3), &ratio, &cost,
                                      &within) == 0 &&
                  ratio > LIT(1.0) && within == 1,
              t, "outside the terminal set is not certified", (double)ratio);
        /* without the terminal ratio and the cost wanted (NULL): the same verdicts */
        check(NMPC_RT(rti_check_plan)(ws, plan, x, x_e, LIT(1e-3), 0, 0, &within) == 0 &&
                  within == 1,
              t, "outside the terminal set, without the ratio and the cost", within);
        within = 0;
        check(NMPC_RT(rti_check_plan)(ws, plan, x, x_e, LIT(0.9), 0, 0, &within) == 1 &&
                  within == 1,
              t, "certified, without the ratio and the cost", within);
        big[1] = LIT(0.02);
        big[5] = plan[5];
        check(NMPC_RT(rti_check_plan)(ws, big, steep, x_e, LIT(0.9), 0, 0, &within) == 0 &&
                  within == 0,
              t, "a rate beyond the bound, without the ratio and the cost", within);
    }
    /* the candidate: certified_plan shifted, u_CTC (saturated) at the end of its rollout */
    {
        real candidate[NZ], x_1[NX], u_ctc[NU];
        memcpy(ws->certified_plan, plan, sizeof plan);
        model_rk4(x, plan + NU, x_1);
        model_ctc(x_1, eta_d, u_ctc);
        for (i = 0; i < NU; ++i) {
            candidate[i] = plan[NU + i];
            candidate[NU + i] = clip(u_ctc[i], u_max[i]);
        }
        cost = NMPC_RT(rti_candidate_cost)(ws, x, x_e, eta_d);
        expected = cost_by_hand(x, candidate, x_e);
        check(close_to(cost, expected, expected), t, "candidate cost",
              (double)(cost - expected));
        for (i = 0; i < NZ; ++i) {
            check(ws->candidate[i] == candidate[i], t, "candidate plan", (double)i);
        }
    }
}

/* ---- the ladder ----------------------------------------------------------------------------- */

static int run(const real x[NX], const real eta_d[3], real u[NU], tc_info *info)
{
    const int status = tc_step(&storage, x, eta_d, u, info);
    int i;
    check(status == info->status, "ladder", "status == info.status", status);
    for (i = 0; i < NU; ++i) {
        check(ABS(u[i]) <= u_max[i], "ladder", "|u_i| <= u_max_i", (double)u[i]);
    }
    return status;
}

#if TC_QP_MAX_ITERATIONS > 0
static void test_ladder(void)
{
    const char *t = "ladder";
    const real eta_d[3] = {LIT(0.0), LIT(0.0), LIT(0.0)};
    const real other_eta_d[3] = {LIT(0.01), LIT(0.0), LIT(0.0)};
    const real start = LIT(0.02);
    real x[NX] = {LIT(0.02), LIT(-0.01), LIT(0.01), LIT(0.0), LIT(0.0), LIT(0.0)};
    real x_next[NX], u[NU];
    workspace *ws = layout_of(&storage);
    tc_info info;
    int k, i, status;
    check(tc_init(&storage) == 0, t, "init", 0);
    for (k = 0; k < 100; ++k) { /* a closed loop on the model (1 s): every plan certified */
        status = run(x, eta_d, u, &info);
        check(status == TC_STATUS_CERTIFIED, t, "certified plan", status);
        check(info.qp_solves >= 1 && info.terminal_ratio <= LIT(1.0) && info.cost == info.cost,
              t, "info of a certified plan", (double)info.terminal_ratio);
        model_rk4(x, u, x_next);
        memcpy(x, x_next, sizeof x);
    }
    check(ABS(x[0]) < LIT(0.1) * start, t, "the loop brings phi towards 0", (double)x[0]);
    /* within the limits but moving outward faster than the torque can stop (no feasible
       subproblem, the same set point): the shifted plan's rollout from x leaves the limits,
       it fails its check and is dropped (docs/method.md §12.6); the soft subproblem's plan */
    x[0] = LIT(0.095);
    x[3] = LIT(0.9);
    status = run(x, eta_d, u, &info);
    check(status == TC_STATUS_FALLBACK_UNCERTIFIED, t, "no shifted plan off its prediction",
          status);
    check(info.state_slack > LIT(0.0), t, "the soft subproblem's slack", (double)info.state_slack);
    check(!ws->has_certified, t, "the certified plan is dropped", ws->has_certified);
    for (i = 0; i < NU; ++i) {
        check(u[i] == clip(ws->plan[i], u_max[i]), t, "the soft plan's torque", (double)u[i]);
    }
    /* beyond the angle bound: the vehicle has left the certified plan's prediction, which is
       dropped; the soft subproblem's plan */
    x[0] = LIT(0.2);
    status = run(x, eta_d, u, &info);
    check(status == TC_STATUS_FALLBACK_UNCERTIFIED, t, "no shifted plan beyond the limits",
          status);
    check(!ws->has_certified, t, "the certified plan is dropped", ws->has_certified);
    /* a new set point: no certified plan for it, the soft subproblem's plan */
    status = run(x, other_eta_d, u, &info);
    check(status == TC_STATUS_FALLBACK_UNCERTIFIED, t, "uncertified plan", status);
    check(!ws->has_certified, t, "the certified plan is dropped", ws->has_certified);
    for (i = 0; i < NU; ++i) {
        check(u[i] == clip(ws->plan[i], u_max[i]), t, "the uncertified plan's torque",
              (double)u[i]);
    }
}
#else
static void test_ladder(void)
{
    const char *t = "ladder (no QP iterations)";
    const real eta_d[3] = {LIT(0.01), LIT(0.0), LIT(0.0)};
    const real x[NX] = {LIT(0.09), LIT(-0.05), LIT(0.2), LIT(0.9), LIT(0.3), LIT(-0.4)};
    const real x_calm[NX] = {LIT(0.012), LIT(-0.004), LIT(0.0), LIT(0.01), LIT(0.0), LIT(0.0)};
    real u[NU], u_law[NU], u_ctc[NU];
    tc_info info;
    int i, status;
    check(tc_init(&storage) == 0, t, "init", 0);
    status = run(x, eta_d, u, &info);
    check(status == TC_STATUS_FALLBACK_LAW, t, "fallback law", status);
    NMPC_RT(rti_fallback_law)(layout_of(&storage), x, eta_d, u_law);
    for (i = 0; i < NU; ++i) {
        check(u[i] == u_law[i], t, "the fallback law's torque", (double)(u[i] - u_law[i]));
    }
    /* phi = 0.09 moving out at 0.9 rad/s: the saturated CTC plan the step started from
       leaves the angle limit (0.108 after two samples), so the law applies; it cannot stop
       phi within the limit either and brakes with its emergency acceleration, mu = -1.8
       (u = J mu on the test model). */
    check(close_to(u[0], -LIT(0.01) * LIT(1.8), LIT(0.018)), t, "emergency braking on phi",
          (double)u[0]);
    /* RTI continuation: the sample's plan (here the saturated CTC plan it started from) is
       kept, for the next sample to shift and solve again, from TERMINAL_SOFT. */
    model_ctc(x, eta_d, u_ctc);
    check(layout_of(&storage)->has_plan, t, "the plan is kept", 0);
    check(layout_of(&storage)->start_level == TERMINAL_SOFT, t,
          "the next subproblem starts relaxed", layout_of(&storage)->start_level);
    for (i = 0; i < NU; ++i) {
        check(layout_of(&storage)->plan[i] == clip(u_ctc[i], u_max[i]), t,
              "the kept plan starts with the saturated CTC torque",
              (double)layout_of(&storage)->plan[i]);
    }
    /* Near the set point the plan the step was linearized along (the saturated CTC plan from
       x) keeps the limits: it is applied as the uncertified plan, not the law. */
    check(tc_init(&storage) == 0, t, "init", 0);
    status = run(x_calm, eta_d, u, &info);
    check(status == TC_STATUS_FALLBACK_UNCERTIFIED, t, "the last plan, continued", status);
    model_ctc(x_calm, eta_d, u_ctc);
    for (i = 0; i < NU; ++i) {
        check(u[i] == clip(u_ctc[i], u_max[i]), t, "the linearized plan's first torque",
              (double)(u[i] - u_ctc[i]));
    }
}
#endif

/* ---- the fallback law ------------------------------------------------------------------- */

/* The largest |v| toward the limit on the side of sign from angle p that the law's viable
   set holds: the stopping point p + v |v| / (2 a) within FALLBACK_ANGLE_MAX, |v| within
   FALLBACK_RATE_MAX. */
static real viable_rate(real p, real sign, real a)
{
    const real room = TC_FALLBACK_ANGLE_MAX - sign * p;
    const real v = NMPC_RT_SQRT(LIT(2.0) * a * (room > LIT(0.0) ? room : LIT(0.0)));
    return sign * (v < TC_FALLBACK_RATE_MAX ? v : TC_FALLBACK_RATE_MAX);
}

/* From a grid of the law's viable set (angles across the range, rates up to the braking
   bound toward either limit, the yaw rate at its bound, set points at +-95 % of the limit),
   200 samples of the test model under the law alone keep |phi|, |theta| <= ANGLE_MAX and
   |omega_x|, |omega_y| <= RATE_MAX (relative 1e-6), the torques finite and within bounds. On
   the test model (a double integrator, W = I, b = 0) this is the exact statement of
   docs/method.md §9. */
static void test_fallback_law(void)
{
    const char *t = "fallback law";
    static const real braking[NU] = TC_FALLBACK_ACCELERATION;
    const real fractions[5] = {LIT(-1.0), LIT(-0.5), LIT(0.0), LIT(0.5), LIT(1.0)};
    const real angle_bound = TC_ANGLE_MAX * (LIT(1.0) + LIT(1e-6));
    const real rate_bound = TC_RATE_MAX * (LIT(1.0) + LIT(1e-6));
    real worst_angle = LIT(0.0), worst_rate = LIT(0.0);
    int a, b, k, i, bad_torque = 0;
    check(tc_init(&storage) == 0, t, "init", 0);
    for (a = 0; a < 45; ++a) {
        for (b = 0; b < 45; ++b) {
            const real p0 = TC_FALLBACK_ANGLE_MAX * (LIT(-1.0) + LIT(0.25) * (real)(a / 5));
            const real p1 = TC_FALLBACK_ANGLE_MAX * (LIT(-1.0) + LIT(0.25) * (real)(b / 5));
            const real f0 = fractions[a % 5], f1 = fractions[b % 5];
            const real side = (a + b) % 2 == 0 ? LIT(1.0) : LIT(-1.0);
            const real eta_d[3] = {LIT(0.095) * side, -LIT(0.095) * side, LIT(3.0) * side};
            real x[NX], x_next[NX], u[NU];
            x[0] = p0;
            x[1] = p1;
            x[2] = LIT(0.0);
            x[3] = ABS(f0) * viable_rate(p0, f0 < LIT(0.0) ? -LIT(1.0) : LIT(1.0), braking[0]);
            x[4] = ABS(f1) * viable_rate(p1, f1 < LIT(0.0) ? -LIT(1.0) : LIT(1.0), braking[1]);
            x[5] = -side * TC_FALLBACK_YAW_RATE_MAX;
            for (k = 0; k < 200; ++k) {
                NMPC_RT(rti_fallback_law)(layout_of(&storage), x, eta_d, u);
                for (i = 0; i < NU; ++i) {
                    bad_torque += !(isfinite(u[i]) && ABS(u[i]) <= u_max[i]);
                }
                model_rk4(x, u, x_next);
                copy(NX, x_next, x);
                for (i = 0; i < 2; ++i) {
                    worst_angle = ABS(x[i]) > worst_angle ? ABS(x[i]) : worst_angle;
                    worst_rate = ABS(x[3 + i]) > worst_rate ? ABS(x[3 + i]) : worst_rate;
                }
            }
        }
    }
    check(bad_torque == 0, t, "finite torques within their bounds", bad_torque);
    check(worst_angle <= angle_bound, t, "|phi|, |theta| <= ANGLE_MAX", (double)worst_angle);
    check(worst_rate <= rate_bound, t, "|omega_x|, |omega_y| <= RATE_MAX", (double)worst_rate);
    /* The grid does reach the limits it keeps: the test is not vacuous. */
    check(worst_angle >= LIT(0.97) * TC_ANGLE_MAX, t, "the angles come near their limit",
          (double)worst_angle);
}

/* ---- the API -------------------------------------------------------------------------------- */

static void expect_refused(const char *what, int status, int expected, const real u[NU],
                           const tc_info *info)
{
    check(status == expected, what, "status", status);
    check(u[0] == 0 && u[1] == 0 && u[2] == 0, what, "u zeroed", (double)u[0]);
    check(info->status == expected && info->qp_solves == 0, what, "info", info->status);
    /* the refusal's info: nothing solved, no plan checked (rti/api.c, refuse) */
    check(info->qp_iterations == 0 && info->multiplier_steps == 0 && info->qp_status == 0 &&
              info->cost_decrease_failed == 0,
          what, "info counts zero", info->qp_iterations);
    check(info->eps == 0 && info->lam == 0 && info->state_slack == 0 &&
              info->terminal_slack == 0,
          what, "info eps, lam and slacks zero", (double)info->eps);
    check(info->cost != info->cost && info->terminal_ratio != info->terminal_ratio, what,
          "info cost and terminal ratio NaN", (double)info->cost);
#ifdef TC_DISTURBANCE
    check(info->disturbance[0] == 0 && info->disturbance[1] == 0 && info->disturbance[2] == 0 &&
              info->disturbance_reset == 0,
          what, "info d_hat zero", (double)info->disturbance[0]);
#endif
    check(memcmp(&storage, &spare, sizeof storage) == 0, what, "workspace untouched", 0);
}

static void test_api(void)
{
    const real x[NX] = {LIT(0.02), LIT(0.01), LIT(0.0), LIT(0.1), LIT(0.0), LIT(-0.1)};
    const real eta_d[3] = {LIT(0.0), LIT(0.0), LIT(0.1)};
    real bad_x[NX], bad_eta_d[3], u[NU], u_clean[NU];
    tc_info info;
    int i, status, status_clean;
    /* never initialized: zero bytes (a static workspace) and garbage */
    memset(&storage, 0, sizeof storage);
    memcpy(&spare, &storage, sizeof storage);
    u[0] = u[1] = u[2] = 9;
    expect_refused("not initialized (zero)", tc_step(&storage, x, eta_d, u, &info),
                   TC_STATUS_NOT_INITIALIZED, u, &info);
    check(tc_prepare(&storage) == TC_STATUS_NOT_INITIALIZED, "prepare", "not initialized", 0);
    memset(&storage, 0xff, sizeof storage);
    memcpy(&spare, &storage, sizeof storage);
    expect_refused("not initialized (0xff)", tc_feedback(&storage, x, eta_d, u, &info),
                   TC_STATUS_NOT_INITIALIZED, u, &info);
    check(tc_init(0) == TC_STATUS_NULL_POINTER, "init", "NULL", 0);
    check(tc_prepare(0) == TC_STATUS_NULL_POINTER, "prepare", "NULL", 0);
    /* an initialized workspace after one step; spare: its bytes */
    check(tc_init(&storage) == 0, "api", "init", 0);
    (void)tc_step(&storage, x, eta_d, u, &info);
    memcpy(&spare, &storage, sizeof storage);
    u[0] = u[1] = u[2] = 9;
    expect_refused("NULL workspace", tc_step(0, x, eta_d, u, &info), TC_STATUS_NULL_POINTER,
                   u, &info);
    expect_refused("NULL x", tc_step(&storage, 0, eta_d, u, &info), TC_STATUS_NULL_POINTER,
                   u, &info);
    expect_refused("NULL eta_d", tc_feedback(&storage, x, 0, u, &info),
                   TC_STATUS_NULL_POINTER, u, &info);
    status = tc_step(&storage, x, eta_d, 0, &info);
    check(status == TC_STATUS_NULL_POINTER && info.status == status, "NULL u", "status", status);
    for (i = 0; i < NX; ++i) {
        const real values[2] = {(real)NAN, (real)INFINITY};
        int v;
        for (v = 0; v < 2; ++v) {
            memcpy(bad_x, x, sizeof x);
            bad_x[i] = i % 2 ? -values[v] : values[v];
            expect_refused("non-finite x", tc_step(&storage, bad_x, eta_d, u, &info),
                           TC_STATUS_NON_FINITE_STATE, u, &info);
        }
    }
    for (i = 0; i < 3; ++i) {
        memcpy(bad_eta_d, eta_d, sizeof eta_d);
        bad_eta_d[i] = (real)NAN;
        expect_refused("non-finite eta_d", tc_feedback(&storage, x, bad_eta_d, u, &info),
                       TC_STATUS_NON_FINITE_SETPOINT, u, &info);
    }
    for (i = 0; i < 2; ++i) { /* |phi_d|, |theta_d| must be below ANGLE_MAX */
        memcpy(bad_eta_d, eta_d, sizeof eta_d);
        bad_eta_d[i] = i ? -TC_ANGLE_MAX : TC_ANGLE_MAX;
        expect_refused("set point out of range", tc_step(&storage, x, bad_eta_d, u, &info),
                       TC_STATUS_SETPOINT_OUT_OF_RANGE, u, &info);
    }
    for (i = 3; i < NX; ++i) { /* |x[3..5]| must be below RATE_INPUT_MAX */
        memcpy(bad_x, x, sizeof x);
        bad_x[i] = i == 4 ? -TC_RATE_INPUT_MAX : TC_RATE_INPUT_MAX;
        expect_refused("absurd rate", tc_step(&storage, bad_x, eta_d, u, &info),
                       TC_STATUS_ABSURD_RATE, u, &info);
    }
    /* the next valid call works as if the bad ones had not happened (spare: never saw them) */
    status = tc_step(&storage, x, eta_d, u, &info);
    status_clean = tc_step(&spare, x, eta_d, u_clean, &info);
    check(status == status_clean && memcmp(u, u_clean, sizeof u) == 0, "api",
          "a valid call after bad ones", status);
    /* prepare + feedback = step */
    check(tc_prepare(&spare) == 0, "api", "prepare", 0);
    status_clean = tc_feedback(&spare, x, eta_d, u_clean, 0);
    status = tc_step(&storage, x, eta_d, u, 0);
    check(status == status_clean && memcmp(u, u_clean, sizeof u) == 0, "api",
          "prepare + feedback = step", status);
    /* the messages */
    {
        const int codes[] = {TC_STATUS_CERTIFIED, TC_STATUS_FALLBACK_SHIFTED,
                             TC_STATUS_FALLBACK_UNCERTIFIED, TC_STATUS_FALLBACK_LAW,
                             TC_STATUS_NULL_POINTER, TC_STATUS_NON_FINITE_STATE,
                             TC_STATUS_NON_FINITE_SETPOINT, TC_STATUS_NOT_INITIALIZED,
                             TC_STATUS_SETPOINT_OUT_OF_RANGE, TC_STATUS_ABSURD_RATE};
        for (i = 0; i < (int)(sizeof codes / sizeof codes[0]); ++i) {
            check(strcmp(tc_status_message(codes[i]), "unknown status") != 0, "messages",
                  "a known code", codes[i]);
        }
        check(strcmp(tc_status_message(12345), "unknown status") == 0, "messages", "unknown",
              0);
    }
    {
        const real eta[3] = {LIT(0.1), LIT(0.2), LIT(0.3)}, omega[3] = {LIT(1.0), LIT(2.0),
                                                                        LIT(3.0)};
        real eta_dot[3] = {0};
        tc_eta_dot_from_body_rates(eta, omega, eta_dot);
        check(eta_dot[0] == omega[0] && eta_dot[2] == omega[2], "eta_dot", "the model's map",
              (double)eta_dot[0]);
        tc_eta_dot_from_body_rates(eta, omega, 0); /* NULL: nothing written */
    }
}

#ifdef TC_DISTURBANCE
static void test_observer(void)
{
    static const real gain[NU * NU] = TC_OBSERVER_GAIN;
    static const real bound[NU] = TC_DISTURBANCE_MAX;
    static const real inertia[NU] = TC_INERTIA;
    const char *t = "observer";
    workspace *ws = layout_of(&storage);
    const real zero[3] = {0}, d_true[NU] = {LIT(0.002), LIT(-0.002), LIT(0.001)};
    real x[NX] = {0}, x1[NX], u[NU], v[NU], ctc[NU];
    tc_info info;
    int i;
    tc_init(&storage);
    check(ws->has_observation == 0, t, "init: no observation", 0);
    for (i = 0; i < NU; ++i) {
        check(ws->disturbance[i] == LIT(0.0), t, "init: d_hat = 0", ws->disturbance[i]);
    }
    (void)tc_step(&storage, x, zero, u, &info);
    for (i = 0; i < NU; ++i) {
        check(info.disturbance[i] == LIT(0.0), t, "first step: d_hat = 0", info.disturbance[i]);
        v[i] = u[i] + d_true[i]; /* the vehicle feels d_true besides u */
    }
    model_rk4(x, v, x1);
    (void)tc_step(&storage, x1, zero, u, &info);
    for (i = 0; i < NU; ++i) { /* rate error delta d / J, times K_o = (1 - p) J / delta */
        const real expected = gain[i * NU + i] * (TC_SAMPLE_TIME * d_true[i] / inertia[i]);
        check(close_to(info.disturbance[i], expected, ABS(expected)), t,
              "one step: d_hat = (1 - p) d", info.disturbance[i]);
        check(info.disturbance[i] == ws->disturbance[i], t, "info reports d_hat", 0);
        check(ABS(u[i]) <= u_max[i], t, "|u| <= u_max", u[i]);
    }
    check(info.disturbance_reset == 0, t, "no reset", 0);
    /* The terminal law cancels d_hat: u_CTC - d_hat, saturated. */
    saturated_ctc(ws, x1, zero, u);
    model_ctc(x1, zero, ctc);
    for (i = 0; i < NU; ++i) {
        check(close_to(u[i], clip(ctc[i] - ws->disturbance[i], u_max[i]), u_max[i]), t,
              "saturated_ctc = clip(u_CTC - d_hat)", u[i]);
    }
    /* A rate error far beyond the bound's: d_hat is clamped. */
    x1[3] = LIT(40.0);
    x1[4] = LIT(-40.0);
    x1[5] = LIT(40.0);
    (void)tc_step(&storage, x1, zero, u, &info);
    check(info.disturbance[0] == bound[0] && info.disturbance[1] == -bound[1] &&
              info.disturbance[2] == bound[2], t, "clamped to +-d_max", info.disturbance[0]);
    /* A torque record that is not finite: the estimate is reset and says so. */
    fill(NU, (real)INFINITY, ws->acted_u);
    (void)tc_step(&storage, x1, zero, u, &info);
    check(info.disturbance_reset == 1, t, "reset reported", info.disturbance_reset);
    for (i = 0; i < NU; ++i) {
        check(info.disturbance[i] == LIT(0.0), t, "reset to zero", info.disturbance[i]);
        check(isfinite(u[i]) && ABS(u[i]) <= u_max[i], t, "finite, bounded torque", u[i]);
    }
    (void)tc_step(&storage, x1, zero, u, &info);
    check(info.disturbance_reset == 0, t, "the next step has no reset", 0);
}
#endif

int main(void)
{
    test_condensing();
    test_certificate();
    test_ladder();
    test_fallback_law();
    test_api();
#ifdef TC_DISTURBANCE
    test_observer();
#endif
    printf("%d checks, %d failures (%s, QP iterations %d)\n", checks, failures,
           TC_SINGLE_PRECISION ? "float" : "double", TC_QP_MAX_ITERATIONS);
    return failures == 0 ? 0 : 1;
}
