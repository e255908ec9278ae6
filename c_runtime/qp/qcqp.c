/*
 * qcqp.c: QP plus one exact ellipsoid by a safeguarded Newton search on its multiplier
 * (see qcqp.h). The numpy mirror generator/reference/qp.py (solve_qcqp) follows it step by step.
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

/* 1/2 z'Hz + g'z from the lower triangle of H; with a change of variables (qp.h, H not
   read) 1/2 w'H_w w + g'z, with T w = z by forward substitution. */
NMPC_RT_NOINLINE static nmpc_rt_real objective(const NMPC_RT(qp_problem) *qp,
                                               const nmpc_rt_real *z)
{
    const int n = qp->n;
    const nmpc_rt_real *H = qp->T != 0 ? qp->H_w : qp->H;
    const nmpc_rt_real *x = z;
    nmpc_rt_real w[NMPC_RT_QP_NMAX];
    nmpc_rt_real quadratic = NMPC_RT_QCQP_ZERO;
    int i;
    if (qp->T != 0) {
        const int ldt = NMPC_RT_QP_STRIDE(qp->ldt, n);
        for (i = 0; i < n; ++i) {
            const nmpc_rt_real *t = qp->T + i * ldt;
            w[i] = (z[i] - nmpc_rt_dot(i, t, w)) / t[i];
        }
        x = w;
    }
    for (i = 0; i < n; ++i) {
        const nmpc_rt_real *row = H + i * NMPC_RT_QP_STRIDE(qp->ldh, n);
        quadratic += x[i] * (NMPC_RT_QCQP_TWO * nmpc_rt_dot(i, row, x) + row[i] * x[i]);
    }
    return NMPC_RT_QCQP_HALF * quadratic + nmpc_rt_dot(n, qp->g, z);
}

/*
 * Upper bound of the objective over the box lb <= z <= ub (s_i = max |bound_i|):
 * 1/2 sum_ij |H_ij| s_i s_j + sum_i |g_i| s_i. With a change of variables (qp.h, H not
 * read) 1/2 sum_ij |(H_w)_ij| sigma_i sigma_j + sum_i |g_i| s_i, where
 * sigma_i = (s_i + sum_{k<i} |T_ik| sigma_k) / |T_ii| bounds |w_i| for T w = z in the box
 * (by induction over the forward substitution). Returns 0 if a bound is absent.
 */
NMPC_RT_NOINLINE static int objective_bound(const NMPC_RT(qp_problem) *qp, nmpc_rt_real *bound)
{
    const int n = qp->n;
    const int ldh = NMPC_RT_QP_STRIDE(qp->ldh, n);
    const nmpc_rt_real *H = qp->T != 0 ? qp->H_w : qp->H;
    nmpc_rt_real s[NMPC_RT_QP_NMAX], sigma[NMPC_RT_QP_NMAX];
    const nmpc_rt_real *x = s;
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
    if (qp->T != 0) {
        const int ldt = NMPC_RT_QP_STRIDE(qp->ldt, n);
        for (i = 0; i < n; ++i) {
            const nmpc_rt_real *t = qp->T + i * ldt;
            nmpc_rt_real sum = s[i];
            for (j = 0; j < i; ++j) {
                sum += NMPC_RT_FABS(t[j]) * sigma[j];
            }
            sigma[i] = sum / NMPC_RT_FABS(t[i]);
        }
        x = sigma;
    }
    for (i = 0; i < n; ++i) {
        nmpc_rt_real row = NMPC_RT_QCQP_ZERO;
        for (j = 0; j < i; ++j) {
            row += NMPC_RT_FABS(H[i * ldh + j]) * x[j];
        }
        quadratic += x[i] * (NMPC_RT_QCQP_TWO * row + NMPC_RT_FABS(H[i * ldh + i]) * x[i]);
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
 * L_H^-T with L_H in ws->qp.Jt, and M' = L_H^-1 Lq' comes from p forward substitutions.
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
 * Without J (see model_build), J2 y = L_H^-T y by back substitution.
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
    if (!ws->qp.inverted) { /* q = 0: z += L_H^-T y */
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
 * storage ws->qp.Jt (strict upper triangle zero) for qp_solve_prepared (without a change of
 * variables; with one, qp_solve_updated). (Lq'Lq)_ij =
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

/* Whether the objective's upper bound over the box (the hard search's infeasibility
   certificate, objective_bound) is still to be computed, absent (a bound is infinite) or
   known: it is computed once, at the first infeasible lam > 0. */
enum objective_bound_state { BOUND_NOT_COMPUTED, BOUND_ABSENT, BOUND_KNOWN };

/* What a phase of the search found: the search goes on, it stops (its result follows from
   the best or the last QP: search_end), or it is done (the result is written). */
enum search_verdict { SEARCH_GOES_ON, SEARCH_STOPS, SEARCH_DONE };

/* The state of one multiplier search, shared by the phases of qcqp_solve. */
typedef struct {
    const NMPC_RT(qp_problem) *qp;
    const NMPC_RT(qcqp_ellipsoid) *ellipsoid;
    const NMPC_RT(qcqp_limits) *limits;
    NMPC_RT(qp_problem) lam_qp;          /* the QP of the Lagrangian at lam */
    const NMPC_RT(qp_working_set) *warm; /* the warm start of the next QP */
    int n, m, p, ldl;
    int soft;   /* lam_max < INF */
    int resume; /* the first QP resumes the stopped one (qcqp.h) */
    nmpc_rt_real lam_scale; /* the lam at which 2 lam Lq'Lq weighs as much as H */
    nmpc_rt_real rho_t;     /* the residual the model aims at: the middle of the band */
    nmpc_rt_real band;      /* the model's tolerance on rho2: a tenth of the band's half width */
    nmpc_rt_real lam, lam_c; /* the multiplier of the next QP; that of the last one */
    nmpc_rt_real lo, hi;     /* the bracket: h(lo) > 0 >= h(hi), each once known */
    int lo_known, hi_known;
    nmpc_rt_real best_lam, best_h; /* the smallest feasible lam so far (its QP: result->qp) */
    int best_known;
    nmpc_rt_real trial_lam, trial_h; /* of the last QP, ws->trial */
    int have_trial;
    int have_terms; /* ws->Ltc = Lq'cq formed */
    int bound;      /* enum objective_bound_state */
    nmpc_rt_real F_ub;
    int steps, iterations, work;
} search_state;

static int valid_search(const NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                        const NMPC_RT(qcqp_ellipsoid) *ellipsoid, nmpc_rt_real lam_start,
                        const NMPC_RT(qcqp_limits) *limits, const NMPC_RT(qcqp_result) *result)
{
    return !(ws == 0 || qp == 0 || ellipsoid == 0 || limits == 0 || result == 0 || qp->n < 1 ||
             qp->n > NMPC_RT_QP_NMAX || qp->m < 0 || qp->m > NMPC_RT_QP_MMAX ||
             (qp->H == 0 && qp->T == 0) ||
             qp->g == 0 || qp->lb == 0 || qp->ub == 0 || ellipsoid->p < 1 ||
             ellipsoid->p > NMPC_RT_QCQP_PMAX || ellipsoid->Lq == 0 || ellipsoid->cq == 0 ||
             !(ellipsoid->r2 > NMPC_RT_QCQP_ZERO) || !finite_real(ellipsoid->r2) ||
             !(lam_start >= NMPC_RT_QCQP_ZERO) || !finite_real(lam_start) ||
             !(limits->lam_max > NMPC_RT_QCQP_ZERO) ||
             !(limits->tolerance > NMPC_RT_QCQP_ZERO &&
               limits->tolerance < NMPC_RT_LITERAL(1.0)) ||
             limits->max_iterations < 0 || limits->max_multiplier_steps < 0 ||
             limits->max_work < 0 || ellipsoid->ldl < 0 ||
             (ellipsoid->ldl > 0 && ellipsoid->ldl < qp->n) || qp->ldh < 0 ||
             (qp->ldh > 0 && qp->ldh < qp->n) || (qp->T != 0 && ellipsoid->Lq_w == 0));
}

/* The search at its start: lam = min(lam_start, lam_max), nothing known, and its scales:
   lam_scale (the lam at which 2 lam Lq'Lq weighs as much as H on average over the diagonal,
   with diag(Lq'Lq) summed in the order lam_hessian uses; with a change of variables in w,
   H_w and Lq_w: the Hessians the solver factors) and the model's target rho_t. */
static void start_search(search_state *s, const NMPC_RT(qp_problem) *qp,
                         const NMPC_RT(qcqp_ellipsoid) *ellipsoid,
                         const NMPC_RT(qp_working_set) *warm_start, nmpc_rt_real lam_start,
                         const NMPC_RT(qcqp_limits) *limits, int resume)
{
    const nmpc_rt_real tolerance = limits->tolerance;
    /* with a change of variables both in w (qp.h: H is not read), H_w and Lq_w */
    const nmpc_rt_real *H = qp->T != 0 ? qp->H_w : qp->H;
    const nmpc_rt_real *Lq = qp->T != 0 ? ellipsoid->Lq_w : ellipsoid->Lq;
    nmpc_rt_real trace_H = NMPC_RT_QCQP_ZERO, trace_LtL = NMPC_RT_QCQP_ZERO;
    int i, k;
    s->qp = qp;
    s->ellipsoid = ellipsoid;
    s->limits = limits;
    s->lam_qp = *qp;
    s->warm = warm_start;
    s->n = qp->n;
    s->m = qp->m;
    s->p = ellipsoid->p;
    s->ldl = NMPC_RT_QP_STRIDE(ellipsoid->ldl, s->n);
    s->soft = limits->lam_max < NMPC_RT_QP_INF;
    s->resume = resume;
    for (i = 0; i < s->n; ++i) {
        nmpc_rt_real column2 = NMPC_RT_QCQP_ZERO;
        for (k = 0; k < s->p; ++k) {
            column2 += Lq[k * s->ldl + i] * Lq[k * s->ldl + i];
        }
        trace_H += H[i * NMPC_RT_QP_STRIDE(qp->ldh, s->n) + i];
        trace_LtL += column2;
    }
    s->lam_scale = trace_LtL > NMPC_RT_QCQP_ZERO ? trace_H / (NMPC_RT_QCQP_TWO * trace_LtL)
                                                 : NMPC_RT_LITERAL(1.0);
    s->rho_t = NMPC_RT_SQRT(ellipsoid->r2 * (NMPC_RT_LITERAL(1.0) - NMPC_RT_QCQP_HALF * tolerance));
    s->band = NMPC_RT_LITERAL(0.05) * tolerance * ellipsoid->r2;
    s->lam = lam_start > limits->lam_max ? limits->lam_max : lam_start;
    s->lam_c = NMPC_RT_QCQP_ZERO;
    s->lo = NMPC_RT_QCQP_ZERO;
    s->hi = NMPC_RT_QCQP_ZERO;
    s->lo_known = 0;
    s->hi_known = 0;
    s->best_lam = NMPC_RT_QCQP_ZERO;
    s->best_h = NMPC_RT_QCQP_ZERO;
    s->best_known = 0;
    s->trial_lam = NMPC_RT_QCQP_ZERO;
    s->trial_h = NMPC_RT_QCQP_ZERO;
    s->have_trial = 0;
    s->have_terms = 0;
    s->bound = BOUND_NOT_COMPUTED;
    s->F_ub = NMPC_RT_QCQP_ZERO;
    s->steps = 0;
    s->iterations = 0;
    s->work = 0;
}

/* finish with the search's counts. */
static int search_result(int status, const NMPC_RT(qp_result) *qp_result, nmpc_rt_real lam,
                         nmpc_rt_real h, const search_state *s, NMPC_RT(qcqp_result) *result)
{
    return finish(status, qp_result, lam, h, s->steps, s->iterations, s->work, s->n, s->m,
                  result);
}

/*
 * The QP of the Lagrangian at lam: H + 2 lam Lq'Lq, g + 2 lam Lq'cq (at lam = 0, the QP
 * itself), if the work budget covers its setup; its iterations get what is left. Its
 * solution goes to ws->trial. SEARCH_STOPS when the budget does not cover a QP after the
 * first; SEARCH_DONE when it does not cover the first (unstarted) or when the QP fails (then
 * the best feasible iterate as INEXACT, else the QP's own status).
 */
static int solve_at_multiplier(NMPC_RT(qcqp_workspace) *ws, search_state *s,
                               NMPC_RT(qcqp_result) *result)
{
    const int n = s->n, p = s->p, max_work = s->limits->max_work;
    const nmpc_rt_real two_lam = NMPC_RT_QCQP_TWO * s->lam;
    const int resumed = s->resume && !s->have_trial;
    const int setup = resumed ? work_charge(PART_RESUME, n, p)
                              : setup_work(n, p, s->lam, s->warm != 0 ? s->warm->size : 0);
    int status, qp_iterations, i;
    if (s->work + setup > max_work) {
        if (!s->have_trial) {
            (void)unstarted(s->warm, s->lam, n, s->m, result);
            return SEARCH_DONE;
        }
        return SEARCH_STOPS;
    }
    qp_iterations = (max_work - s->work - setup) / work_charge(PART_ITERATION, n, p);
    if (s->limits->max_iterations - s->iterations < qp_iterations) {
        qp_iterations = s->limits->max_iterations - s->iterations;
    }
    if (s->lam == NMPC_RT_QCQP_ZERO) {
        s->lam_qp.g = s->qp->g;
    } else {
        if (!s->have_terms) {
            NMPC_RT(matvec_transposed)(p, n, s->ellipsoid->Lq, s->ldl, s->ellipsoid->cq,
                                       ws->Ltc);
            s->have_terms = 1;
        }
        for (i = 0; i < n; ++i) {
            ws->g_lam[i] = s->qp->g[i] + two_lam * ws->Ltc[i];
        }
        s->lam_qp.g = ws->g_lam;
        if (!resumed && s->qp->T == 0) {
            lam_hessian(ws, s->qp, s->ellipsoid, two_lam);
        }
    }
    if (resumed) {
        status = NMPC_RT(qp_resume)(&ws->qp, &s->lam_qp, qp_iterations, &ws->trial);
    } else if (s->lam != NMPC_RT_QCQP_ZERO && s->qp->T != 0) {
        /* with a change of variables: H_w + 2 lam Lq_w'Lq_w by updates of H_w's factor (in
           float the sum's rounding, eps 2 lam ||Lq_w||^2, exceeds H_w's small eigenvalues
           at the penalized QPs' multipliers: NOT_POSITIVE_DEFINITE) */
        status = NMPC_RT(qp_solve_updated)(&ws->qp, &s->lam_qp, s->ellipsoid->Lq_w, p, s->ldl,
                                           NMPC_RT_SQRT(two_lam), s->warm, qp_iterations,
                                           &ws->trial);
    } else if (s->lam == NMPC_RT_QCQP_ZERO) {
        status = NMPC_RT(qp_solve)(&ws->qp, &s->lam_qp, s->warm, qp_iterations, &ws->trial);
    } else {
        status = NMPC_RT(qp_solve_prepared)(&ws->qp, &s->lam_qp, s->warm, qp_iterations,
                                            &ws->trial);
    }
    if (status == NMPC_RT_QP_INVALID_INPUT) {
        (void)invalid(result);
        return SEARCH_DONE;
    }
    s->iterations += ws->trial.iterations;
    s->work += setup + work_charge(PART_ITERATION, n, p) * ws->trial.iterations;
    if (status != NMPC_RT_QP_SOLVED) {
        if (s->best_known) {
            (void)search_result(NMPC_RT_QCQP_INEXACT, &result->qp, s->best_lam, s->best_h, s,
                                result);
            return SEARCH_DONE;
        }
        (void)search_result(status, &ws->trial, s->lam, NMPC_RT_QCQP_ZERO, s, result);
        result->resumable = status == NMPC_RT_QP_MAX_ITERATIONS;
        return SEARCH_DONE;
    }
    s->warm = &ws->trial.active;
    s->have_trial = 1;
    return SEARCH_GOES_ON;
}

/* The dual certificate of a hard search at an infeasible lam > 0: phi(lam) = f(z) + lam h (a
   lower bound of the QCQP's optimum) above the objective's upper bound over the box proves
   that no z of the box meets the ellipsoid. */
static int infeasibility_certified(search_state *s, const nmpc_rt_real *z, nmpc_rt_real h)
{
    nmpc_rt_real phi;
    if (s->bound == BOUND_NOT_COMPUTED) {
        s->bound = objective_bound(s->qp, &s->F_ub) ? BOUND_KNOWN : BOUND_ABSENT;
    }
    if (s->bound != BOUND_KNOWN) {
        return 0;
    }
    phi = objective(s->qp, z) + s->lam * h;
    return phi - s->F_ub > NMPC_RT_QP_FEAS_TOL * (s->F_ub + NMPC_RT_FABS(phi));
}

/*
 * What the trial's h(lam) = ||Lq z + cq||^2 - r2 says. Feasible (h <= 0): lam bounds the
 * bracket from above, and the smallest feasible lam is the best (the closest to active: h is
 * nonincreasing); SOLVED at lam = 0 or with h in the band. Infeasible: lam bounds it from
 * below; PENALIZED at a soft search's lam_max, INFEASIBLE when a hard search's dual
 * certificate proves it (at lam = 0, phi = f(z) <= F_ub: not tried). A hard search that goes
 * on keeps its first QP for qcqp_relaxed_after_hard.
 */
static int assess_trial(NMPC_RT(qcqp_workspace) *ws, search_state *s,
                        NMPC_RT(qcqp_result) *result)
{
    const nmpc_rt_real lam = s->lam, r2 = s->ellipsoid->r2;
    nmpc_rt_real rho2, h;
    residual_at(ws, s->ellipsoid, s->ldl, s->n, ws->trial.z);
    rho2 = nmpc_rt_dot(s->p, ws->residual, ws->residual);
    h = rho2 - r2;
    s->trial_lam = lam;
    s->trial_h = h;
    if (h <= NMPC_RT_QCQP_ZERO) {
        if (!s->best_known || lam < s->best_lam) {
            copy_result(&ws->trial, s->n, s->m, &result->qp);
            s->best_lam = lam;
            s->best_h = h;
            s->best_known = 1;
        }
        s->hi = lam;
        s->hi_known = 1;
        if (lam == NMPC_RT_QCQP_ZERO || h >= -s->limits->tolerance * r2) {
            (void)search_result(NMPC_RT_QP_SOLVED, &ws->trial, lam, h, s, result);
            return SEARCH_DONE;
        }
    } else {
        s->lo = lam;
        s->lo_known = 1;
        if (s->soft && lam == s->limits->lam_max) {
            (void)search_result(NMPC_RT_QCQP_PENALIZED, &ws->trial, lam, h, s, result);
            return SEARCH_DONE;
        }
        if (!s->soft && lam > NMPC_RT_QCQP_ZERO && infeasibility_certified(s, ws->trial.z, h)) {
            (void)search_result(NMPC_RT_QP_INFEASIBLE, &ws->trial, lam, h, s, result);
            return SEARCH_DONE;
        }
    }
    if (!s->soft && s->steps == 0) {
        copy_result(&ws->trial, s->n, s->m, &ws->first);
        ws->first_lam = lam;
        ws->first_h = h;
        ws->first_work = s->work;
        ws->first_kept = 1;
    }
    return SEARCH_GOES_ON;
}

/* Whether the search takes another multiplier step: within its multiplier limit, with a
   bracket wider than the rounding noise of h (else no further progress), and with the
   budget covering the residual model (charged here). */
static int may_take_step(search_state *s)
{
    const int model = work_charge(PART_MODEL, s->n, s->p);
    if (s->steps >= s->limits->max_multiplier_steps) {
        return 0;
    }
    if (s->lo_known && s->hi_known && s->hi - s->lo <= NMPC_RT_SQRT(NMPC_RT_MACHINE_EPS) * s->hi) {
        return 0;
    }
    if (s->work + model > s->limits->max_work) {
        return 0;
    }
    s->work += model;
    return 1;
}

/*
 * The next lam: the root of the residual model of the last QP's active set (its first step
 * is Newton on psi = 1/rho - 1/rho_t), safeguarded. With a feasible lam known, the root
 * inside the bracket, lam = 0 while untried, else the bracket's middle; before, a growth-
 * limited step up, capped at lam_max. SEARCH_STOPS when a hard search's model root lies
 * beyond what its multiplier budget reaches. *model_kept: the prediction converged and the
 * safeguards kept it (solve_by_model may then end the step without a QP).
 */
static int next_multiplier(NMPC_RT(qcqp_workspace) *ws, search_state *s, int *model_kept)
{
    const nmpc_rt_real lam = s->lam, hi = s->hi, lam_max = s->limits->lam_max;
    nmpc_rt_real next = NMPC_RT_QCQP_ZERO, model_next;
    int newton_ok, converged;
    model_build(ws, s->ellipsoid->Lq, s->ldl, s->p, s->n);
    newton_ok = predict_multiplier(ws, s->p, lam, s->lo_known ? s->lo : NMPC_RT_QCQP_ZERO,
                                   s->hi_known, hi, s->rho_t, s->band, &next, &converged) &&
                finite_real(next);
    model_next = next;
    if (s->hi_known) {
        const nmpc_rt_real left = s->lo_known ? s->lo : NMPC_RT_QCQP_ZERO;
        if (newton_ok && next > left && next < hi) {
            /* Newton point inside the bracket */
        } else if (newton_ok && !s->lo_known && next <= NMPC_RT_QCQP_ZERO) {
            next = NMPC_RT_QCQP_ZERO; /* lam = 0 not tried yet: it may be the solution */
        } else {
            next = NMPC_RT_QCQP_HALF * (left + hi);
        }
    } else {
        /* no feasible lam yet (h > 0 here, so a Newton step increases lam) */
        const nmpc_rt_real base = lam > s->lam_scale ? lam : s->lam_scale;
        if (!newton_ok || next <= lam) {
            next = NMPC_RT_QCQP_TWO * base; /* no slope, or no progress (rounding) */
        } else if (next > NMPC_RT_QCQP_GROWTH * base) {
            if (!s->soft) {
                const nmpc_rt_real reachable =
                    reach(base, s->limits->max_multiplier_steps - s->steps);
                if (next > reachable && model_dual_feasible(ws, s->ellipsoid->Lq, s->ldl, s->p,
                                                            s->n, reachable - lam)) {
                    return SEARCH_STOPS; /* the model's root is beyond the multiplier budget */
                }
            }
            next = NMPC_RT_QCQP_GROWTH * base;
        }
        if (next > lam_max) {
            next = lam_max;
        }
    }
    s->lam_c = lam;
    s->lam = next;
    ++s->steps;
    *model_kept = newton_ok && converged && next == model_next;
    return SEARCH_GOES_ON;
}

/*
 * The model's solution at a kept prediction (next_multiplier): if it is optimal there and h
 * is in the band, no further QP is needed (SEARCH_DONE, SOLVED). A constraint that enters on
 * the way joins the model's working set in the factorization at lam_c (qp_hold), one whose
 * multiplier turns negative leaves it (qp_release; no QP), and the model predicts again
 * (s->lam), at most NMPC_RT_QCQP_MODEL_CHANGES times in this step. Else SEARCH_GOES_ON: the
 * next QP, at s->lam.
 */
static int solve_by_model(NMPC_RT(qcqp_workspace) *ws, search_state *s,
                          NMPC_RT(qcqp_result) *result)
{
    const NMPC_RT(qcqp_ellipsoid) *ellipsoid = s->ellipsoid;
    const int n = s->n, p = s->p, ldl = s->ldl;
    const nmpc_rt_real *z_c = ws->trial.z;
    int changes = 0;
    for (;;) {
        int entering, entering_side, leaving, converged;
        nmpc_rt_real next;
        if (model_solution(ws, &s->lam_qp, ellipsoid->Lq, ldl, p, z_c, &entering,
                           &entering_side, &leaving)) {
            nmpc_rt_real h;
            residual_at(ws, ellipsoid, ldl, n, ws->trial.z);
            h = nmpc_rt_dot(p, ws->residual, ws->residual) - ellipsoid->r2;
            if (h <= NMPC_RT_QCQP_ZERO && h >= -s->limits->tolerance * ellipsoid->r2) {
                (void)search_result(NMPC_RT_QP_SOLVED, &ws->trial, s->lam, h, s, result);
                return SEARCH_DONE;
            }
            return SEARCH_GOES_ON;
        }
        if (changes >= NMPC_RT_QCQP_MODEL_CHANGES ||
            s->work + work_charge(PART_CHANGE, n, p) > s->limits->max_work) {
            return SEARCH_GOES_ON;
        }
        s->work += work_charge(PART_CHANGE, n, p);
        if (leaving >= 0) {
            NMPC_RT(qp_release)(&ws->qp, &s->lam_qp, leaving, z_c, ws->held_z);
            model_after_release(ws, ellipsoid->Lq, ldl, p, n);
        } else if (NMPC_RT(qp_hold)(&ws->qp, &s->lam_qp, entering, entering_side, z_c,
                                    ws->held_z, ws->M, NMPC_RT_QP_NMAX, p)) {
            model_after_hold(ws, p, n);
        } else {
            return SEARCH_GOES_ON;
        }
        ++changes;
        z_c = ws->held_z;
        residual_at(ws, ellipsoid, ldl, n, z_c);
        if (!predict_multiplier(ws, p, s->lam_c, s->lo_known ? s->lo : NMPC_RT_QCQP_ZERO,
                                s->hi_known, s->hi, s->rho_t, s->band, &next, &converged) ||
            !converged || !finite_real(next) || (s->hi_known && !(next < s->hi)) ||
            next > s->limits->lam_max) {
            return SEARCH_GOES_ON;
        }
        s->lam = next;
    }
}

/* One multiplier step: the QP at lam, what its h says, and the next lam (with the model's
   solution there when the prediction is kept). */
static int multiplier_step(NMPC_RT(qcqp_workspace) *ws, search_state *s,
                           NMPC_RT(qcqp_result) *result)
{
    int verdict, model_kept;
    verdict = solve_at_multiplier(ws, s, result);
    if (verdict != SEARCH_GOES_ON) {
        return verdict;
    }
    verdict = assess_trial(ws, s, result);
    if (verdict != SEARCH_GOES_ON) {
        return verdict;
    }
    if (!may_take_step(s)) {
        return SEARCH_STOPS;
    }
    verdict = next_multiplier(ws, s, &model_kept);
    if (verdict != SEARCH_GOES_ON || !model_kept) {
        return verdict;
    }
    return solve_by_model(ws, s, result);
}

/* The result of a search that stopped before an exact solution: the best feasible QP as
   INEXACT, else the last QP (h > 0 there): soft, a plan of the penalty problem with the
   weight lam (qcqp.h), INEXACT; hard, MAX_ITERATIONS. */
static int search_end(const NMPC_RT(qcqp_workspace) *ws, const search_state *s,
                      NMPC_RT(qcqp_result) *result)
{
    if (s->best_known) {
        return search_result(NMPC_RT_QCQP_INEXACT, &result->qp, s->best_lam, s->best_h, s,
                             result);
    }
    return search_result(s->soft ? NMPC_RT_QCQP_INEXACT : NMPC_RT_QP_MAX_ITERATIONS, &ws->trial,
                         s->trial_lam, s->trial_h, s, result);
}

int NMPC_RT(qcqp_solve)(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                        const NMPC_RT(qcqp_ellipsoid) *ellipsoid,
                        const NMPC_RT(qp_working_set) *warm_start, nmpc_rt_real lam_start,
                        const NMPC_RT(qcqp_limits) *limits, int resume,
                        NMPC_RT(qcqp_result) *result)
{
    search_state s;
    int verdict;
    if (!valid_search(ws, qp, ellipsoid, lam_start, limits, result)) {
        return invalid(result);
    }
    ws->first_kept = 0;
    start_search(&s, qp, ellipsoid, warm_start, lam_start, limits, resume);
    do {
        verdict = multiplier_step(ws, &s, result);
    } while (verdict == SEARCH_GOES_ON);
    return verdict == SEARCH_DONE ? result->status : search_end(ws, &s, result);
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
                                     const NMPC_RT(qcqp_limits) *limits,
                                     NMPC_RT(qcqp_result) *result)
{
    const nmpc_rt_real lam = ws->first_lam, h = ws->first_h;
    int status = NMPC_RT_QCQP_INEXACT;
    if (!ws->first_kept || limits->max_multiplier_steps != 0 || lam > limits->lam_max ||
        ws->first.iterations > limits->max_iterations || ws->first_work > limits->max_work) {
        return 0;
    }
    if (h <= NMPC_RT_QCQP_ZERO) {
        if (lam == NMPC_RT_QCQP_ZERO || h >= -limits->tolerance * ellipsoid->r2) {
            status = NMPC_RT_QP_SOLVED;
        }
    } else if (lam == limits->lam_max) {
        status = NMPC_RT_QCQP_PENALIZED;
    }
    ws->first_kept = 0;
    (void)finish(status, &ws->first, lam, h, 0, ws->first.iterations, ws->first_work, qp->n,
                 qp->m, result);
    return 1;
}
