/*
 * qcqp.c: QP plus one exact ellipsoid by a safeguarded Newton search on its multiplier
 * (see qcqp.h). The numpy mirror generator/problem/qp.py (solve_qcqp) follows it step by step.
 */
#include "qcqp.h"

#include "linalg.h"

#define NMPC_RT_QCQP_ZERO NMPC_RT_LITERAL(0.0)
#define NMPC_RT_QCQP_HALF NMPC_RT_LITERAL(0.5)
#define NMPC_RT_QCQP_TWO NMPC_RT_LITERAL(2.0)
/* Before a feasible lam is known, a Newton step may grow lam by at most this factor (of
   max(lam, lam_scale)), so that H + 2 lam Lq'Lq stays well conditioned. */
#define NMPC_RT_QCQP_GROWTH NMPC_RT_LITERAL(10.0)
/* Newton steps on the residual model per multiplier step. */
#define NMPC_RT_QCQP_MODEL_STEPS 20
/* Working-set changes by the residual model per multiplier step: constraints held (qp_hold)
   or released (qp_release) in the factorization instead of a new QP. */
#define NMPC_RT_QCQP_MODEL_CHANGES 4
/* The model has no slope where s <= SLOPE_TOL trace(K) rho2: K = M M' carries rounding
   errors of about n MACHINE_EPS |M|^2 <= n MACHINE_EPS trace(K), so below that s (and a
   Newton step from it) is rounding noise, e.g. when the active constraints pin Lq z and
   only K's rounding errors respond to mu. */
#define NMPC_RT_QCQP_SLOPE_TOL (NMPC_RT_LITERAL(256.0) * NMPC_RT_MACHINE_EPS)

static int finite_real(nmpc_rt_real x)
{
    return x == x && NMPC_RT_FABS(x) < NMPC_RT_QP_INF;
}

/* 1/2 z'Hz + g'z from the lower triangle of H. */
static nmpc_rt_real objective(const NMPC_RT(qp_problem) *qp, const nmpc_rt_real *z)
{
    const int n = qp->n;
    nmpc_rt_real quadratic = NMPC_RT_QCQP_ZERO;
    int i;
    for (i = 0; i < n; ++i) {
        const nmpc_rt_real *row = qp->H + i * NMPC_RT_QP_STRIDE(qp->ldh, n);
        quadratic += z[i] * (NMPC_RT_QCQP_TWO * nmpc_rt_dot(i, row, z) + row[i] * z[i]);
    }
    return NMPC_RT_QCQP_HALF * quadratic + nmpc_rt_dot(n, qp->g, z);
}

/*
 * Upper bound of the objective over the box lb <= z <= ub (s_i = max |bound_i|):
 * 1/2 sum_ij |H_ij| s_i s_j + sum_i |g_i| s_i. Returns 0 if a bound is absent.
 */
NMPC_RT_NOINLINE static int objective_bound(const NMPC_RT(qp_problem) *qp, nmpc_rt_real *bound)
{
    const int n = qp->n;
    const int ldh = NMPC_RT_QP_STRIDE(qp->ldh, n);
    nmpc_rt_real s[NMPC_RT_QP_NMAX];
    nmpc_rt_real quadratic = NMPC_RT_QCQP_ZERO, linear = NMPC_RT_QCQP_ZERO;
    int i, j;
    for (i = 0; i < n; ++i) {
        const nmpc_rt_real lower = NMPC_RT_FABS(qp->lb[i]);
        const nmpc_rt_real upper = NMPC_RT_FABS(qp->ub[i]);
        if (!(lower < NMPC_RT_QP_INF && upper < NMPC_RT_QP_INF)) {
            return 0;
        }
        s[i] = lower > upper ? lower : upper;
    }
    for (i = 0; i < n; ++i) {
        nmpc_rt_real row = NMPC_RT_QCQP_ZERO;
        for (j = 0; j < i; ++j) {
            row += NMPC_RT_FABS(qp->H[i * ldh + j]) * s[j];
        }
        quadratic += s[i] * (NMPC_RT_QCQP_TWO * row + NMPC_RT_FABS(qp->H[i * ldh + i]) * s[i]);
        linear += NMPC_RT_FABS(qp->g[i]) * s[i];
    }
    *bound = NMPC_RT_QCQP_HALF * quadratic + linear;
    return 1;
}

/* K = M M' from the r columns of M. */
static void model_gram(NMPC_RT(qcqp_workspace) *ws, int p, int r)
{
    int a, b;
    for (a = 0; a < p; ++a) {
        for (b = 0; b <= a; ++b) {
            const nmpc_rt_real k = nmpc_rt_dot(r, ws->M + a * NMPC_RT_QP_NMAX,
                                               ws->M + b * NMPC_RT_QP_NMAX);
            ws->K[a * NMPC_RT_QCQP_PMAX + b] = k;
            ws->K[b * NMPC_RT_QCQP_PMAX + a] = k;
        }
    }
}

/*
 * The residual model of the current QP's active set: with the active constraints held and
 * lam = lam_c + mu, the QP solution is z(mu) = z_c + J2 y(mu) (J2: rows q..n-1 of Jt, with
 * J2' H_lam_c J2 = I), and its residual is Lq z(mu) + cq = (I + 2 mu K)^-1 e, where
 * e = Lq z_c + cq and K = M M', M = Lq J2 (p x p, so the model costs O(p^3) per mu).
 * model_build forms M and K; model_eval gives rho2 = ||w||^2, w = (I + 2 mu K)^-1 e, and
 * s = w'(I + 2 mu K)^-1 K w, so that d rho2 / d mu = -4 s. Returns 0 if I + 2 mu K is not
 * positive definite.
 * When the QP never formed J (ws->qp.inverted = 0: no constraint entered, q = 0), J2 = J =
 * L^-T with L in ws->qp.Jt, and M' = L^-1 Lq' comes from p forward substitutions.
 */
NMPC_RT_NOINLINE static void model_build(NMPC_RT(qcqp_workspace) *ws, const nmpc_rt_real *Lq, int ldl, int p,
                        int n)
{
    const int q = ws->qp.q;
    const int r = n - q;
    int a, k;
    for (a = 0; a < p; ++a) {
        nmpc_rt_real *row = ws->M + a * NMPC_RT_QP_NMAX;
        if (ws->qp.inverted) {
            NMPC_RT(matvec)(r, n, ws->qp.Jt + q * NMPC_RT_QP_NMAX, NMPC_RT_QP_NMAX,
                            Lq + a * ldl, row);
        } else {
            for (k = 0; k < n; ++k) {
                row[k] = Lq[a * ldl + k];
            }
            NMPC_RT(lower_solve)(n, ws->qp.Jt, NMPC_RT_QP_NMAX, row);
        }
    }
    model_gram(ws, p, r);
}

/*
 * The model after a change of W in its factorization, without forming M = Lq J2 again: J2's
 * columns change by one. qp_hold rotated M's columns with J2's (the companion), and its
 * column 0 now belongs to the new J1: M loses it. qp_release moved row q of Jt (q after the
 * drop) from J1 to J2: M gains Lq times it as its column 0.
 */
NMPC_RT_NOINLINE static void model_after_hold(NMPC_RT(qcqp_workspace) *ws, int p, int n)
{
    const int r = n - ws->qp.q;
    int a, k;
    for (a = 0; a < p; ++a) {
        nmpc_rt_real *row = ws->M + a * NMPC_RT_QP_NMAX;
        for (k = 0; k < r; ++k) {
            row[k] = row[k + 1];
        }
    }
    model_gram(ws, p, r);
}

NMPC_RT_NOINLINE static void model_after_release(NMPC_RT(qcqp_workspace) *ws,
                                                 const nmpc_rt_real *Lq, int ldl, int p, int n)
{
    const int q = ws->qp.q, r = n - q;
    int a, k;
    for (a = 0; a < p; ++a) {
        nmpc_rt_real *row = ws->M + a * NMPC_RT_QP_NMAX;
        for (k = r - 1; k > 0; --k) {
            row[k] = row[k - 1];
        }
        row[0] = nmpc_rt_dot(n, ws->qp.Jt + q * NMPC_RT_QP_NMAX, Lq + a * ldl);
    }
    model_gram(ws, p, r);
}

static int model_eval(NMPC_RT(qcqp_workspace) *ws, int p, nmpc_rt_real mu, nmpc_rt_real *rho2,
                      nmpc_rt_real *s)
{
    const nmpc_rt_real two_mu = NMPC_RT_QCQP_TWO * mu;
    int a, b;
    for (a = 0; a < p; ++a) {
        ws->model_w[a] = ws->residual[a];
    }
    if (mu == NMPC_RT_QCQP_ZERO) { /* I + 2 mu K = I: w = e and t = K e, without a factor */
        NMPC_RT(matvec)(p, p, ws->K, NMPC_RT_QCQP_PMAX, ws->model_w, ws->model_t);
        *rho2 = nmpc_rt_dot(p, ws->model_w, ws->model_w);
        *s = nmpc_rt_dot(p, ws->model_w, ws->model_t);
        return 1;
    }
    for (a = 0; a < p; ++a) {
        for (b = 0; b <= a; ++b) {
            ws->model_factor[a * NMPC_RT_QCQP_PMAX + b] =
                (a == b ? NMPC_RT_LITERAL(1.0) : NMPC_RT_QCQP_ZERO) +
                two_mu * ws->K[a * NMPC_RT_QCQP_PMAX + b];
        }
    }
    if (NMPC_RT(cholesky)(p, ws->model_factor, NMPC_RT_QCQP_PMAX, NMPC_RT_QP_PD_TOL) != 0) {
        return 0;
    }
    NMPC_RT(lower_solve)(p, ws->model_factor, NMPC_RT_QCQP_PMAX, ws->model_w);
    NMPC_RT(lower_transposed_solve)(p, ws->model_factor, NMPC_RT_QCQP_PMAX, ws->model_w);
    NMPC_RT(matvec)(p, p, ws->K, NMPC_RT_QCQP_PMAX, ws->model_w, ws->model_t);
    NMPC_RT(lower_solve)(p, ws->model_factor, NMPC_RT_QCQP_PMAX, ws->model_t);
    NMPC_RT(lower_transposed_solve)(p, ws->model_factor, NMPC_RT_QCQP_PMAX, ws->model_t);
    *rho2 = nmpc_rt_dot(p, ws->model_w, ws->model_w);
    *s = nmpc_rt_dot(p, ws->model_w, ws->model_t);
    return 1;
}

/*
 * The lam in [lam_lo, lam_hi] (lam_hi only if has_hi) where the residual model reaches
 * rho_t: Newton on 1/rho(mu), which is concave in mu, so that the iterates end left of (or
 * at) the model's root and converge to it monotonically; stops when rho2 is within
 * tolerance r2 / 20 of rho_t^2 (a tenth of the acceptance band's half width), at a clamped
 * end, where the slope vanishes (NMPC_RT_QCQP_SLOPE_TOL), or after
 * NMPC_RT_QCQP_MODEL_STEPS steps. Returns 0 when the model has no slope at mu = 0.
 */
NMPC_RT_NOINLINE static int predict_multiplier(NMPC_RT(qcqp_workspace) *ws, int p, nmpc_rt_real lam,
                              nmpc_rt_real lam_lo, int has_hi, nmpc_rt_real lam_hi,
                              nmpc_rt_real rho_t, nmpc_rt_real band, nmpc_rt_real *prediction,
                              int *converged)
{
    const nmpc_rt_real rho_t2 = rho_t * rho_t;
    nmpc_rt_real mu = NMPC_RT_QCQP_ZERO, rho2, s, trace_K = NMPC_RT_QCQP_ZERO, slope_tol;
    int k;
    *converged = 0;
    for (k = 0; k < p; ++k) {
        trace_K += ws->K[k * NMPC_RT_QCQP_PMAX + k];
    }
    slope_tol = NMPC_RT_QCQP_SLOPE_TOL * trace_K;
    if (!model_eval(ws, p, mu, &rho2, &s) || !(s > slope_tol * rho2)) {
        return 0;
    }
    for (k = 0; k < NMPC_RT_QCQP_MODEL_STEPS; ++k) {
        const nmpc_rt_real rho = NMPC_RT_SQRT(rho2);
        nmpc_rt_real next = mu + (rho - rho_t) * rho2 / (NMPC_RT_QCQP_TWO * rho_t * s);
        if (next < lam_lo - lam) {
            next = lam_lo - lam;
        }
        if (has_hi && next > lam_hi - lam) {
            next = lam_hi - lam;
        }
        if (next == mu) {
            break;
        }
        mu = next;
        if (!model_eval(ws, p, mu, &rho2, &s)) {
            break;
        }
        if (NMPC_RT_FABS(rho2 - rho_t2) <= band) {
            *converged = 1; /* model_w is w at mu */
            break;
        }
        if (!(s > slope_tol * rho2)) {
            break;
        }
    }
    ws->model_mu = mu;
    *prediction = lam + mu;
    return 1;
}

/* Whether the multipliers of the model's working set stay >= 0 at lam_c + mu (as in
   model_solution). */
NMPC_RT_NOINLINE static int model_dual_feasible(NMPC_RT(qcqp_workspace) *ws,
                                                const nmpc_rt_real *Lq, int ldl, int p, int n,
                                                nmpc_rt_real mu)
{
    const int q = ws->qp.q;
    const nmpc_rt_real two_mu = NMPC_RT_QCQP_TWO * mu;
    nmpc_rt_real rho2, s;
    int k;
    if (!model_eval(ws, p, mu, &rho2, &s)) {
        return 0;
    }
    NMPC_RT(matvec_transposed)(p, n, Lq, ldl, ws->model_w, ws->model_v);
    NMPC_RT(matvec)(q, n, ws->qp.Jt, NMPC_RT_QP_NMAX, ws->model_v, ws->model_u);
    NMPC_RT(upper_solve)(q, ws->qp.R, NMPC_RT_QP_NMAX, ws->model_u);
    for (k = 0; k < q; ++k) {
        if (!(ws->qp.u[k] + two_mu * ws->model_u[k] >= NMPC_RT_QCQP_ZERO)) {
            return 0;
        }
    }
    return 1;
}

/*
 * The QP solution at lam_c + mu by the residual model (after a converged prediction), with
 * the working set W of the factorization held: z = z_c + J2 y, y = -2 mu M'w, and the active
 * multipliers u = u_c + 2 mu R^-1 J1' Lq'w (from the KKT system of W: J1'H_c J2 = 0,
 * J1'N = R). If it is optimal (u >= 0 and no inactive constraint violated, the solver's own
 * tests), writes it into ws->trial (0 iterations, W as its active set) and returns 1. Else
 * returns 0 with the change of W it needs: *leaving, the active position of the most
 * negative u (the constraint that leaves W), or when every u >= 0, *entering, the most
 * violated inactive constraint (side in *entering_side; the one that enters W first); the
 * other is -1.
 * Without J (see model_build), J2 y = L^-T y by back substitution.
 */
NMPC_RT_NOINLINE static int model_solution(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *lam_qp,
                          const nmpc_rt_real *Lq, int ldl, int p, const nmpc_rt_real *z_c,
                          int *entering, int *entering_side, int *leaving)
{
    const int n = lam_qp->n, m = lam_qp->m, q = ws->qp.q;
    const nmpc_rt_real two_mu = NMPC_RT_QCQP_TWO * ws->model_mu;
    nmpc_rt_real violation, most_negative = NMPC_RT_QCQP_ZERO;
    int k, side = NMPC_RT_QP_LOWER;
    *entering = -1;
    *leaving = -1;
    for (k = 0; k < n; ++k) {
        ws->model_z[k] = z_c[k];
    }
    for (k = 0; k < n - q; ++k) { /* y_k = -2 mu (M'w)_k; z += y_k J2_k */
        nmpc_rt_real mw = NMPC_RT_QCQP_ZERO;
        int a;
        for (a = 0; a < p; ++a) {
            mw += ws->M[a * NMPC_RT_QP_NMAX + k] * ws->model_w[a];
        }
        if (ws->qp.inverted) {
            nmpc_rt_axpy(n, -two_mu * mw, ws->qp.Jt + (q + k) * NMPC_RT_QP_NMAX, ws->model_z);
        } else {
            ws->qp.work[k] = -two_mu * mw;
        }
    }
    if (!ws->qp.inverted) { /* q = 0: z += L^-T y */
        NMPC_RT(lower_transposed_solve)(n, ws->qp.Jt, NMPC_RT_QP_NMAX, ws->qp.work);
        for (k = 0; k < n; ++k) {
            ws->model_z[k] += ws->qp.work[k];
        }
    }
    NMPC_RT(matvec_transposed)(p, n, Lq, ldl, ws->model_w, ws->model_v);
    NMPC_RT(matvec)(q, n, ws->qp.Jt, NMPC_RT_QP_NMAX, ws->model_v, ws->model_u);
    NMPC_RT(upper_solve)(q, ws->qp.R, NMPC_RT_QP_NMAX, ws->model_u);
    for (k = 0; k < q; ++k) {
        ws->model_u[k] = ws->qp.u[k] + two_mu * ws->model_u[k];
        if (ws->model_u[k] < most_negative) {
            most_negative = ws->model_u[k];
            *leaving = k;
        }
    }
    if (*leaving >= 0) {
        return 0;
    }
    *entering = NMPC_RT(qp_most_violated)(&ws->qp, lam_qp, ws->model_z, &side, &violation);
    if (*entering >= 0) {
        *entering_side = side;
        return 0;
    }
    for (k = 0; k < n; ++k) {
        ws->trial.z[k] = ws->model_z[k];
        ws->trial.y_bounds[k] = NMPC_RT_QCQP_ZERO;
    }
    for (k = 0; k < m; ++k) {
        ws->trial.y_rows[k] = NMPC_RT_QCQP_ZERO;
    }
    for (k = 0; k < q; ++k) {
        const int c = ws->qp.active_constraint[k];
        const nmpc_rt_real y = ws->qp.active_side[k] == NMPC_RT_QP_LOWER ? ws->model_u[k]
                                                                         : -ws->model_u[k];
        if (c < m) {
            ws->trial.y_rows[c] = y;
        } else {
            ws->trial.y_bounds[c - m] = y;
        }
    }
    ws->trial.active.size = q;
    for (k = 0; k < q; ++k) {
        ws->trial.active.constraint[k] = ws->qp.active_constraint[k];
        ws->trial.active.side[k] = ws->qp.active_side[k];
    }
    ws->trial.iterations = 0;
    return 1;
}

/*
 * The Hessian of the QP at lam > 0, H + 2 lam Lq'Lq (lower triangle), into the QP's factor
 * storage ws->qp.Jt (strict upper triangle zero) for qp_solve_prepared. (Lq'Lq)_ij =
 * sum_k Lq_ki Lq_kj is summed in the order k = 0, 1, ..., p - 1, four entries of a row at a
 * time so that Lq_ki is loaded once for them.
 */
NMPC_RT_NOINLINE static void lam_hessian(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                        const NMPC_RT(qcqp_ellipsoid) *ellipsoid, nmpc_rt_real two_lam)
{
    const int n = qp->n, p = ellipsoid->p;
    const int ldh = NMPC_RT_QP_STRIDE(qp->ldh, n), ldl = NMPC_RT_QP_STRIDE(ellipsoid->ldl, n);
    const nmpc_rt_real *Lq = ellipsoid->Lq;
    int i, j, k;
    for (i = 0; i < n; ++i) {
        const nmpc_rt_real *H = qp->H + i * ldh;
        nmpc_rt_real *out = ws->qp.Jt + i * NMPC_RT_QP_NMAX;
        for (j = 0; j + 3 <= i; j += 4) {
            nmpc_rt_real s0 = NMPC_RT_QCQP_ZERO, s1 = NMPC_RT_QCQP_ZERO;
            nmpc_rt_real s2 = NMPC_RT_QCQP_ZERO, s3 = NMPC_RT_QCQP_ZERO;
            for (k = 0; k < p; ++k) {
                const nmpc_rt_real *row = Lq + k * ldl;
                const nmpc_rt_real a = row[i];
                s0 += a * row[j];
                s1 += a * row[j + 1];
                s2 += a * row[j + 2];
                s3 += a * row[j + 3];
            }
            out[j] = H[j] + two_lam * s0;
            out[j + 1] = H[j + 1] + two_lam * s1;
            out[j + 2] = H[j + 2] + two_lam * s2;
            out[j + 3] = H[j + 3] + two_lam * s3;
        }
        for (; j <= i; ++j) {
            nmpc_rt_real s = NMPC_RT_QCQP_ZERO;
            for (k = 0; k < p; ++k) {
                s += Lq[k * ldl + i] * Lq[k * ldl + j];
            }
            out[j] = H[j] + two_lam * s;
        }
        for (j = i + 1; j < n; ++j) {
            out[j] = NMPC_RT_QCQP_ZERO;
        }
    }
}

/* The largest lam that `steps` growth-limited multiplier steps reach from base. */
static nmpc_rt_real reach(nmpc_rt_real base, int steps)
{
    int k;
    for (k = 0; k < steps; ++k) {
        base *= NMPC_RT_QCQP_GROWTH;
    }
    return base;
}

/* ws->residual = Lq z + cq */
static void residual_at(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qcqp_ellipsoid) *ellipsoid,
                        int ldl, int n, const nmpc_rt_real *z)
{
    int k;
    NMPC_RT(matvec)(ellipsoid->p, n, ellipsoid->Lq, ldl, z, ws->residual);
    for (k = 0; k < ellipsoid->p; ++k) {
        ws->residual[k] += ellipsoid->cq[k];
    }
}

static void copy_result(const NMPC_RT(qp_result) *from, int n, int m, NMPC_RT(qp_result) *to)
{
    int k;
    if (from == to) {
        return;
    }
    to->status = from->status;
    to->iterations = from->iterations;
    for (k = 0; k < n; ++k) {
        to->z[k] = from->z[k];
        to->y_bounds[k] = from->y_bounds[k];
    }
    for (k = 0; k < m; ++k) {
        to->y_rows[k] = from->y_rows[k];
    }
    to->active.size = from->active.size;
    for (k = 0; k < from->active.size; ++k) {
        to->active.constraint[k] = from->active.constraint[k];
        to->active.side[k] = from->active.side[k];
    }
}

/* The result. One that rounding broke (a non-finite z, lam or h: the factors' numerical
   breakdown) is no solution, NOT_POSITIVE_DEFINITE, so that it never becomes a plan: the
   plan is the next linearization point, and one NaN in it stops every later QP. */
static int finish(int status, const NMPC_RT(qp_result) *qp_result, nmpc_rt_real lam,
                  nmpc_rt_real h, int steps, int iterations, int work, int n, int m,
                  NMPC_RT(qcqp_result) *result)
{
    int k;
    if (status == NMPC_RT_QP_SOLVED || status == NMPC_RT_QCQP_INEXACT ||
        status == NMPC_RT_QCQP_PENALIZED) {
        int finite = finite_real(lam) && finite_real(h);
        for (k = 0; k < n; ++k) {
            finite = finite && finite_real(qp_result->z[k]);
        }
        if (!finite) {
            status = NMPC_RT_QP_NOT_POSITIVE_DEFINITE;
        }
    }
    copy_result(qp_result, n, m, &result->qp);
    result->status = status;
    result->lam = lam;
    result->h = h;
    result->multiplier_steps = steps;
    result->iterations = iterations;
    result->work = work;
    result->resumable = 0;
    return status;
}

/* A charge fitted at the reference size, at a size whose operation count is `count` (that of
   the reference: `reference`): charge count / reference rounded up, never below the fit.
   Exact in 32-bit arithmetic (the quotient and the remainder are scaled apart) while the
   counts stay below 2^31: n up to 1,000. */
static int scaled_charge(int charge, long count, long reference)
{
    const long whole = count / reference, rest = count % reference;
    const long scaled = charge * whole + (charge * rest + reference - 1) / reference;
    return scaled > charge ? (int)scaled : charge;
}

/* The parts of a search charged on its budget (qcqp.h NMPC_RT_QCQP_WORK_*). */
enum { PART_QP, PART_RESUME, PART_HESSIAN, PART_WARM_START, PART_ITERATION, PART_MODEL,
       PART_CHANGE };

/* The operation count of a part, a shape in n and p (measured on the Cortex-M4F at n = 15,
   30, 60; docs/method.md §8.11): only its ratio to the reference's is used. */
static long operation_count(int part, long n, long p)
{
    switch (part) {
    case PART_QP:
        return 30 * n * n + n * n * n; /* the products and the optimality pass; the factors */
    case PART_RESUME:
        return n * n;
    case PART_HESSIAN:
        return 6 * p * n * n + n * n * n; /* Lq'Lq; the factorization of the prepared QP */
    case PART_WARM_START:
        return 50 * n + 3 * n * n;
    case PART_ITERATION:
        return 25 * n + 3 * n * n;
    case PART_MODEL:
        return p * (8 + n);
    default: /* PART_CHANGE */
        return n * n + p * n;
    }
}

/* The charge of a part at n variables and p ellipsoid rows: the fitted constant up to the
   reference size, scaled above it. NOINLINE: called where a charge is needed, it keeps the
   charges out of qcqp_solve's frame, which is on the deepest stack chain. */
NMPC_RT_NOINLINE static int work_charge(int part, int n, int p)
{
    static const int fitted[] = {NMPC_RT_QCQP_WORK_QP, NMPC_RT_QCQP_WORK_RESUME,
                                 NMPC_RT_QCQP_WORK_HESSIAN, NMPC_RT_QCQP_WORK_WARM_START,
                                 NMPC_RT_QCQP_WORK_ITERATION, NMPC_RT_QCQP_WORK_MODEL,
                                 NMPC_RT_QCQP_WORK_CHANGE};
    if (n <= NMPC_RT_QCQP_WORK_REFERENCE_N && p <= NMPC_RT_QCQP_WORK_REFERENCE_P) {
        return fitted[part]; /* every count is at most the reference's */
    }
    return scaled_charge(fitted[part], operation_count(part, n, p),
                         operation_count(part, NMPC_RT_QCQP_WORK_REFERENCE_N,
                                         NMPC_RT_QCQP_WORK_REFERENCE_P));
}

void NMPC_RT(qcqp_work_charges)(int n, int p, NMPC_RT(qcqp_work) *charges)
{
    charges->qp = work_charge(PART_QP, n, p);
    charges->resume = work_charge(PART_RESUME, n, p);
    charges->hessian = work_charge(PART_HESSIAN, n, p);
    charges->warm_start = work_charge(PART_WARM_START, n, p);
    charges->iteration = work_charge(PART_ITERATION, n, p);
    charges->model = work_charge(PART_MODEL, n, p);
    charges->change = work_charge(PART_CHANGE, n, p);
}

/* The work charged for a QP at lam from a warm start of the given size, before its
   iterations (qcqp.h). */
static int setup_work(int n, int p, nmpc_rt_real lam, int warm_start_size)
{
    return work_charge(PART_QP, n, p) +
           (lam > NMPC_RT_QCQP_ZERO ? work_charge(PART_HESSIAN, n, p) : 0) +
           work_charge(PART_WARM_START, n, p) * warm_start_size;
}

/* A search whose budget does not cover its first QP: MAX_ITERATIONS where it started (z = 0,
   no multipliers, the warm start as the active set; warm may point into result->qp). */
static int unstarted(const NMPC_RT(qp_working_set) *warm, nmpc_rt_real lam, int n, int m,
                     NMPC_RT(qcqp_result) *result)
{
    int k;
    const int size = warm != 0 ? warm->size : 0;
    for (k = 0; k < size; ++k) {
        result->qp.active.constraint[k] = warm->constraint[k];
        result->qp.active.side[k] = warm->side[k];
    }
    result->qp.active.size = size;
    for (k = 0; k < n; ++k) {
        result->qp.z[k] = NMPC_RT_QCQP_ZERO;
        result->qp.y_bounds[k] = NMPC_RT_QCQP_ZERO;
    }
    for (k = 0; k < m; ++k) {
        result->qp.y_rows[k] = NMPC_RT_QCQP_ZERO;
    }
    result->qp.status = NMPC_RT_QP_MAX_ITERATIONS;
    result->qp.iterations = 0;
    return finish(NMPC_RT_QP_MAX_ITERATIONS, &result->qp, lam, NMPC_RT_QCQP_ZERO, 0, 0, 0, n, m,
                  result);
}

static int invalid(NMPC_RT(qcqp_result) *result)
{
    if (result != 0) {
        result->status = NMPC_RT_QP_INVALID_INPUT;
        result->lam = NMPC_RT_QCQP_ZERO;
        result->h = NMPC_RT_QCQP_ZERO;
        result->multiplier_steps = 0;
        result->iterations = 0;
        result->work = 0;
        result->resumable = 0;
        result->qp.status = NMPC_RT_QP_INVALID_INPUT;
        result->qp.iterations = 0;
        result->qp.active.size = 0;
    }
    return NMPC_RT_QP_INVALID_INPUT;
}

int NMPC_RT(qcqp_solve)(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                        const NMPC_RT(qcqp_ellipsoid) *ellipsoid,
                        const NMPC_RT(qp_working_set) *warm_start, nmpc_rt_real lam_start,
                        nmpc_rt_real lam_max, int max_iterations, int max_multiplier_steps,
                        int max_work, nmpc_rt_real tolerance, int resume,
                        NMPC_RT(qcqp_result) *result)
{
    NMPC_RT(qp_problem) lam_qp;
    const NMPC_RT(qp_working_set) *warm = warm_start;
    nmpc_rt_real F_ub = NMPC_RT_QCQP_ZERO, lam_scale, rho_t, trace_H = NMPC_RT_QCQP_ZERO,
                 trace_LtL = NMPC_RT_QCQP_ZERO;
    nmpc_rt_real lam = lam_start, lam_c, lo = NMPC_RT_QCQP_ZERO, hi = NMPC_RT_QCQP_ZERO;
    nmpc_rt_real best_lam = NMPC_RT_QCQP_ZERO, best_h = NMPC_RT_QCQP_ZERO;
    nmpc_rt_real trial_lam = NMPC_RT_QCQP_ZERO, trial_h = NMPC_RT_QCQP_ZERO; /* of ws->trial */
    int lo_known = 0, hi_known = 0, best_known = 0, have_terms = 0, have_bound = -1, soft;
    int n, m, p, ldl, i, k, steps = 0, iterations = 0, work = 0, have_trial = 0;

    if (ws == 0 || qp == 0 || ellipsoid == 0 || result == 0 || qp->n < 1 ||
        qp->n > NMPC_RT_QP_NMAX || qp->m < 0 || qp->m > NMPC_RT_QP_MMAX || qp->H == 0 ||
        qp->g == 0 || qp->lb == 0 || qp->ub == 0 || ellipsoid->p < 1 ||
        ellipsoid->p > NMPC_RT_QCQP_PMAX || ellipsoid->Lq == 0 || ellipsoid->cq == 0 ||
        !(ellipsoid->r2 > NMPC_RT_QCQP_ZERO) || !finite_real(ellipsoid->r2) ||
        !(lam_start >= NMPC_RT_QCQP_ZERO) || !finite_real(lam_start) ||
        !(lam_max > NMPC_RT_QCQP_ZERO) ||
        !(tolerance > NMPC_RT_QCQP_ZERO && tolerance < NMPC_RT_LITERAL(1.0)) ||
        max_iterations < 0 || max_multiplier_steps < 0 || max_work < 0 || ellipsoid->ldl < 0 ||
        (ellipsoid->ldl > 0 && ellipsoid->ldl < qp->n) || qp->ldh < 0 ||
        (qp->ldh > 0 && qp->ldh < qp->n)) {
        return invalid(result);
    }
    n = qp->n;
    m = qp->m;
    p = ellipsoid->p;
    ldl = NMPC_RT_QP_STRIDE(ellipsoid->ldl, n);
    soft = lam_max < NMPC_RT_QP_INF;
    ws->first_kept = 0;
    if (lam > lam_max) {
        lam = lam_max;
    }

    /* The scale of the search: the lam at which 2 lam Lq'Lq weighs as much as H (on average
       over the diagonal), with diag(Lq'Lq) summed in the order lam_hessian uses. */
    for (i = 0; i < n; ++i) {
        nmpc_rt_real column2 = NMPC_RT_QCQP_ZERO;
        for (k = 0; k < p; ++k) {
            column2 += ellipsoid->Lq[k * ldl + i] * ellipsoid->Lq[k * ldl + i];
        }
        trace_H += qp->H[i * NMPC_RT_QP_STRIDE(qp->ldh, n) + i];
        trace_LtL += column2;
    }
    lam_scale = trace_LtL > NMPC_RT_QCQP_ZERO ? trace_H / (NMPC_RT_QCQP_TWO * trace_LtL)
                                              : NMPC_RT_LITERAL(1.0);
    rho_t = NMPC_RT_SQRT(ellipsoid->r2 * (NMPC_RT_LITERAL(1.0) - NMPC_RT_QCQP_HALF * tolerance));

    lam_qp = *qp;
    for (;;) {
        nmpc_rt_real rho2, h, two_lam = NMPC_RT_QCQP_TWO * lam, next, model_next;
        int status, newton_ok, converged, qp_iterations;
        /* The QP of the Lagrangian at lam: H + 2 lam Lq'Lq, g + 2 lam Lq'cq (at lam = 0, the
           QP itself), if the work budget covers its setup; its iterations get what is left. */
        const int resumed = resume && !have_trial;
        const int setup = resumed ? work_charge(PART_RESUME, n, p)
                                  : setup_work(n, p, lam, warm != 0 ? warm->size : 0);
        if (work + setup > max_work) {
            if (!have_trial) {
                return unstarted(warm, lam, n, m, result);
            }
            break;
        }
        qp_iterations = (max_work - work - setup) / work_charge(PART_ITERATION, n, p);
        if (max_iterations - iterations < qp_iterations) {
            qp_iterations = max_iterations - iterations;
        }
        if (lam == NMPC_RT_QCQP_ZERO) {
            lam_qp.g = qp->g;
        } else {
            if (!have_terms) {
                NMPC_RT(matvec_transposed)(p, n, ellipsoid->Lq, ldl, ellipsoid->cq, ws->Ltc);
                have_terms = 1;
            }
            for (i = 0; i < n; ++i) {
                ws->g_lam[i] = qp->g[i] + two_lam * ws->Ltc[i];
            }
            lam_qp.g = ws->g_lam;
            if (!resumed) {
                lam_hessian(ws, qp, ellipsoid, two_lam);
            }
        }
        if (resumed) {
            status = NMPC_RT(qp_resume)(&ws->qp, &lam_qp, qp_iterations, &ws->trial);
        } else if (lam == NMPC_RT_QCQP_ZERO) {
            status = NMPC_RT(qp_solve)(&ws->qp, &lam_qp, warm, qp_iterations, &ws->trial);
        } else {
            status = NMPC_RT(qp_solve_prepared)(&ws->qp, &lam_qp, warm, qp_iterations,
                                                &ws->trial);
        }
        if (status == NMPC_RT_QP_INVALID_INPUT) {
            return invalid(result);
        }
        iterations += ws->trial.iterations;
        work += setup + work_charge(PART_ITERATION, n, p) * ws->trial.iterations;
        if (status != NMPC_RT_QP_SOLVED) {
            if (best_known) {
                return finish(NMPC_RT_QCQP_INEXACT, &result->qp, best_lam, best_h, steps,
                              iterations, work, n, m, result);
            }
            (void)finish(status, &ws->trial, lam, NMPC_RT_QCQP_ZERO, steps, iterations, work, n,
                         m, result);
            result->resumable = status == NMPC_RT_QP_MAX_ITERATIONS;
            return status;
        }
        warm = &ws->trial.active;
        have_trial = 1;

        /* h(lam) = ||Lq z + cq||^2 - r2 */
        residual_at(ws, ellipsoid, ldl, n, ws->trial.z);
        rho2 = nmpc_rt_dot(p, ws->residual, ws->residual);
        h = rho2 - ellipsoid->r2;
        trial_lam = lam;
        trial_h = h;
        if (h <= NMPC_RT_QCQP_ZERO) {
            /* feasible: the smallest feasible lam is the closest to active (h nonincreasing) */
            if (!best_known || lam < best_lam) {
                copy_result(&ws->trial, n, m, &result->qp);
                best_lam = lam;
                best_h = h;
                best_known = 1;
            }
            hi = lam;
            hi_known = 1;
            if (lam == NMPC_RT_QCQP_ZERO || h >= -tolerance * ellipsoid->r2) {
                return finish(NMPC_RT_QP_SOLVED, &ws->trial, lam, h, steps, iterations, work, n, m,
                              result);
            }
        } else {
            lo = lam;
            lo_known = 1;
            if (soft && lam == lam_max) {
                return finish(NMPC_RT_QCQP_PENALIZED, &ws->trial, lam, h, steps, iterations,
                              work, n, m, result);
            }
            if (!soft && have_bound < 0 && lam > NMPC_RT_QCQP_ZERO) {
                have_bound = objective_bound(qp, &F_ub); /* at lam = 0, phi <= F_ub */
            }
            if (have_bound > 0 && lam > NMPC_RT_QCQP_ZERO) {
                /* dual certificate: phi(lam) = f(z) + lam h > max of f over the box */
                const nmpc_rt_real phi = objective(qp, ws->trial.z) + lam * h;
                if (phi - F_ub > NMPC_RT_QP_FEAS_TOL * (F_ub + NMPC_RT_FABS(phi))) {
                    return finish(NMPC_RT_QP_INFEASIBLE, &ws->trial, lam, h, steps,
                                  iterations, work, n, m, result);
                }
            }
        }
        if (!soft && steps == 0) {
            /* the search goes on: keep its first QP for qcqp_relaxed_after_hard */
            copy_result(&ws->trial, n, m, &ws->first);
            ws->first_lam = lam;
            ws->first_h = h;
            ws->first_work = work;
            ws->first_kept = 1;
        }
        if (steps >= max_multiplier_steps) {
            break;
        }
        if (lo_known && hi_known && hi - lo <= NMPC_RT_SQRT(NMPC_RT_MACHINE_EPS) * hi) {
            break; /* the bracket is at the rounding noise of h: no further progress */
        }
        if (work + work_charge(PART_MODEL, n, p) > max_work) {
            break;
        }
        work += work_charge(PART_MODEL, n, p);

        /* Next lam: the root of the residual model of this QP's active set (its first
           step is Newton on psi = 1/rho - 1/rho_t). */
        model_build(ws, ellipsoid->Lq, ldl, p, n);
        next = NMPC_RT_QCQP_ZERO;
        newton_ok = predict_multiplier(ws, p, lam, lo_known ? lo : NMPC_RT_QCQP_ZERO,
                                       hi_known, hi, rho_t,
                                       NMPC_RT_LITERAL(0.05) * tolerance * ellipsoid->r2,
                                       &next, &converged) &&
                    finite_real(next);
        model_next = next;
        if (hi_known) {
            const nmpc_rt_real left = lo_known ? lo : NMPC_RT_QCQP_ZERO;
            if (newton_ok && next > left && next < hi) {
                /* Newton point inside the bracket */
            } else if (newton_ok && !lo_known && next <= NMPC_RT_QCQP_ZERO) {
                next = NMPC_RT_QCQP_ZERO; /* lam = 0 not tried yet: it may be the solution */
            } else {
                next = NMPC_RT_QCQP_HALF * (left + hi);
            }
        } else {
            /* no feasible lam yet (h > 0 here, so a Newton step increases lam) */
            const nmpc_rt_real base = lam > lam_scale ? lam : lam_scale;
            if (!newton_ok || next <= lam) {
                next = NMPC_RT_QCQP_TWO * base; /* no slope, or no progress (rounding) */
            } else if (next > NMPC_RT_QCQP_GROWTH * base) {
                if (!soft) {
                    const nmpc_rt_real reachable = reach(base, max_multiplier_steps - steps);
                    if (next > reachable &&
                        model_dual_feasible(ws, ellipsoid->Lq, ldl, p, n, reachable - lam)) {
                        break; /* the model's root is beyond what the multiplier budget reaches */
                    }
                }
                next = NMPC_RT_QCQP_GROWTH * base;
            }
            if (next > lam_max) {
                next = lam_max;
            }
        }
        lam_c = lam;
        lam = next;
        ++steps;
        /* The model's solution at a converged prediction that the safeguards kept: if it
           is optimal there and h is in the band, no further QP is needed. A constraint that
           enters on the way joins the model's working set in the factorization at lam_c
           (qp_hold), one whose multiplier turns negative leaves it (qp_release; no QP), and
           the model predicts again, at most NMPC_RT_QCQP_MODEL_CHANGES times in this step. */
        if (newton_ok && converged && next == model_next) {
            const nmpc_rt_real *z_c = ws->trial.z;
            int changes = 0;
            for (;;) {
                int entering, entering_side, leaving;
                if (model_solution(ws, &lam_qp, ellipsoid->Lq, ldl, p, z_c, &entering,
                                   &entering_side, &leaving)) {
                    residual_at(ws, ellipsoid, ldl, n, ws->trial.z);
                    h = nmpc_rt_dot(p, ws->residual, ws->residual) - ellipsoid->r2;
                    if (h <= NMPC_RT_QCQP_ZERO && h >= -tolerance * ellipsoid->r2) {
                        return finish(NMPC_RT_QP_SOLVED, &ws->trial, lam, h, steps,
                                      iterations, work, n, m, result);
                    }
                    break;
                }
                if (changes >= NMPC_RT_QCQP_MODEL_CHANGES ||
                    work + work_charge(PART_CHANGE, n, p) > max_work) {
                    break;
                }
                work += work_charge(PART_CHANGE, n, p);
                if (leaving >= 0) {
                    NMPC_RT(qp_release)(&ws->qp, &lam_qp, leaving, z_c, ws->held_z);
                    model_after_release(ws, ellipsoid->Lq, ldl, p, n);
                } else if (NMPC_RT(qp_hold)(&ws->qp, &lam_qp, entering, entering_side, z_c,
                                            ws->held_z, ws->M, NMPC_RT_QP_NMAX, p)) {
                    model_after_hold(ws, p, n);
                } else {
                    break;
                }
                ++changes;
                z_c = ws->held_z;
                residual_at(ws, ellipsoid, ldl, n, z_c);
                if (!predict_multiplier(ws, p, lam_c, lo_known ? lo : NMPC_RT_QCQP_ZERO,
                                        hi_known, hi, rho_t,
                                        NMPC_RT_LITERAL(0.05) * tolerance * ellipsoid->r2, &next,
                                        &converged) ||
                    !converged || !finite_real(next) || (hi_known && !(next < hi)) ||
                    next > lam_max) {
                    break;
                }
                lam = next;
            }
        }
    }
    if (best_known) {
        return finish(NMPC_RT_QCQP_INEXACT, &result->qp, best_lam, best_h, steps, iterations,
                      work, n, m, result);
    }
    /* the last QP (h was > 0 there); soft: a plan of the penalty problem with the weight
       lam (qcqp.h) */
    return finish(soft ? NMPC_RT_QCQP_INEXACT : NMPC_RT_QP_MAX_ITERATIONS, &ws->trial, trial_lam,
                  trial_h, steps, iterations, work, n, m, result);
}

/*
 * The relaxed search that follows a failed hard one on the same problem, from the same warm
 * start and lam_start, when it may take no multiplier step: its only QP, at lam_start, is
 * the hard search's first QP (kept by qcqp_solve), so its result follows from that QP by
 * qcqp_solve's own tests, without solving it again. Returns 0 (nothing written) when the
 * hard search kept no first QP, when lam_start > lam_max (the relaxed search's first QP is
 * then at lam_max), when a multiplier step is allowed or when that QP took more than
 * max_iterations iterations; the caller then calls qcqp_solve.
 */
int NMPC_RT(qcqp_relaxed_after_hard)(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                                     const NMPC_RT(qcqp_ellipsoid) *ellipsoid,
                                     nmpc_rt_real lam_max, int max_iterations,
                                     int max_multiplier_steps, int max_work,
                                     nmpc_rt_real tolerance, NMPC_RT(qcqp_result) *result)
{
    const nmpc_rt_real lam = ws->first_lam, h = ws->first_h;
    int status = NMPC_RT_QCQP_INEXACT;
    if (!ws->first_kept || max_multiplier_steps != 0 || lam > lam_max ||
        ws->first.iterations > max_iterations || ws->first_work > max_work) {
        return 0;
    }
    if (h <= NMPC_RT_QCQP_ZERO) {
        if (lam == NMPC_RT_QCQP_ZERO || h >= -tolerance * ellipsoid->r2) {
            status = NMPC_RT_QP_SOLVED;
        }
    } else if (lam == lam_max) {
        status = NMPC_RT_QCQP_PENALIZED;
    }
    ws->first_kept = 0;
    (void)finish(status, &ws->first, lam, h, 0, ws->first.iterations, ws->first_work, qp->n,
                 qp->m, result);
    return 1;
}
