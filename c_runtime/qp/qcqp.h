/*
 * qcqp.h: the QP of qp.h plus one exact convex quadratic constraint
 *
 *     ||Lq z + cq||^2 <= r2        (Lq: p x n, row-major; r2 > 0)
 *
 * solved by a one-dimensional search on its multiplier lam >= 0. For a given lam, the
 * Lagrangian minimizer z(lam) over the linear constraints is the QP with
 *     H + 2 lam Lq'Lq,   g + 2 lam Lq'cq,
 * and h(lam) = ||Lq z(lam) + cq||^2 - r2 is the derivative of the (concave) dual function,
 * hence nonincreasing. The solution is lam = 0 if h(0) <= 0, else a root of h.
 *
 * The search: after each QP (at lam_c, active set W), the next lam is the root of the
 * residual model of W: with W's constraints held, the QP solution at lam_c + mu has the
 * residual Lq z + cq = (I + 2 mu K)^-1 e, e = Lq z(lam_c) + cq, K = M M', M = Lq J2 (J2 the
 * null-space part of the QP factorization, J2' (H + 2 lam_c Lq'Lq) J2 = I): a p x p secular
 * equation, solved by Newton on 1/||residual|| - 1/rho_t, rho_t^2 = r2 (1 - tolerance/2)
 * (1/rho is concave in mu, so these iterates converge monotonically from the left). The
 * model also gives the QP solution at the predicted lam without a new factorization (z,
 * and the active multipliers by the KKT system of W): when it is optimal there (multipliers
 * >= 0, no inactive constraint violated: the solver's own tests) and h is in the band, the
 * search ends without another QP. When a constraint enters W on the way (the model's
 * solution violates it), it is held: added to W in the factorization at lam_c by the
 * Goldfarb-Idnani full step onto it (qp_hold, no new factorization); when an active
 * multiplier turns negative there, its constraint is released (qp_release, the mirror); the
 * model of the changed set predicts again, up to NMPC_RT_QCQP_MODEL_CHANGES times per
 * multiplier step. Most problems need one QP, or two when W changes beyond that.
 * A bracket [lo, hi] (h(lo) > 0 >= h(hi)) is kept; a prediction outside it is replaced by
 * its midpoint, and before any feasible point is known, a lam whose model has no slope is
 * doubled (at least to trace(H) / (2 ||Lq||_F^2), in w with a change of variables: trace(H_w)
 * / (2 ||Lq_w||_F^2)) and a prediction grows lam by at most a
 * factor 10. Every QP is warm-started from the active set of the previous lam.
 *
 * Acceptance (status SOLVED): lam = 0 with h(0) <= 0, or h(lam) in [-tolerance r2, 0]
 * (feasible, and active within the relative tolerance: the Newton target is the middle of
 * that band). Recommended tolerance: 1e-6 in double, 1e-3 in float. The band must exceed
 * the rounding noise of h, about cond(H) MACHINE_EPS relative (z(lam) carries that error).
 *
 * Infeasibility (status INFEASIBLE): the lam = 0 QP is infeasible (the linear constraints
 * have no common point), or the dual certificate phi(lam) = f(z(lam)) + lam h(lam) > F_ub
 * holds, where F_ub = sum_ij |H_ij| / 2 + sum_i |g_i| (scaled by max(|lb_i|, |ub_i|)) bounds
 * the objective f over the box lb <= z <= ub (with a change of variables the bound in w of
 * qcqp.c objective_bound): weak duality gives phi(lam) <= f(z) for every
 * feasible z, so no z satisfies the linear constraints and the ellipsoid. The certificate
 * needs every bound finite; without it an infeasible problem ends with MAX_ITERATIONS.
 *
 * Limits: at most max_multiplier_steps lam values after the first, max_iterations
 * active-set iterations in total over all QPs and max_work work units (above: a QP, a
 * residual model or a model change that the budget left does not cover is not started, and
 * a QP gets the iterations the budget covers); the search also stops when the bracket is
 * below sqrt(MACHINE_EPS) hi (h is then at its rounding noise). When it stops so: INEXACT
 * with the best feasible iterate (the smallest feasible lam tried, closest to active), else
 * MAX_ITERATIONS with the last iterate. When the budget does not cover even the first QP:
 * MAX_ITERATIONS with z = 0, zero multipliers, lam = lam_start and the warm start as the
 * active set (the search has not moved). A failed QP at lam > 0 ends the search the same
 * way (INEXACT if a feasible iterate is known, else the QP's status; NOT_POSITIVE_DEFINITE
 * there means H + 2 lam Lq'Lq lost definiteness in rounding at a huge lam: the ellipsoid is
 * out of reach of the linear constraints in this precision).
 *
 * Soft constraint (lam_max < NMPC_RT_QP_INF): the problem becomes the exact L1 penalty
 *     minimize 1/2 z'Hz + g'z + lam_max max(0, ||Lq z + cq||^2 - r2)
 * over the linear constraints, whose multiplier is min(lam*, lam_max): lam is capped at
 * lam_max, and when h(lam_max) > 0 the QP at lam_max is the solution (status PENALIZED).
 * The infeasibility certificate is not used then. Every QP solution at a lam in
 * [0, lam_max] meets the linear constraints, so a search stopped by its multiplier limit
 * with no feasible iterate returns the last one as INEXACT (a plan of the penalized problem
 * with a smaller weight), never MAX_ITERATIONS. lam_max = NMPC_RT_QP_INF (or +INFINITY)
 * keeps the constraint hard.
 *
 * The returned z satisfies the KKT conditions of the QCQP up to the band:
 *     H z + g + 2 lam Lq'(Lq z + cq) = A' y_rows + y_bounds    (signs as in qp.h).
 */
#ifndef NMPC_RT_QCQP_H
#define NMPC_RT_QCQP_H

#include "qp.h"

/*
 * The work of a search (its limits' max_work), in units of about 1,000 Cortex-M4F
 * instructions (float, -O2; docs/method.md §8.11): each part is charged before it runs and
 * runs only if the budget still covers it. A QP costs its setup, QP + HESSIAN (at lam > 0) +
 * WARM_START per constraint of its warm start (a resumed one: RESUME), and ITERATION per
 * active-set iteration, which it gets at most (budget left after the setup) / ITERATION of;
 * a multiplier step's residual model costs MODEL, each constraint it holds or releases
 * CHANGE. The charges follow the QP's size (qcqp_work_charges): the constants below, fitted
 * at n = 15, 16 and p = 6, up to that size, and above it each constant scaled by its part's
 * operation count (qcqp.c operation_count, polynomials of n and p measured on the
 * Cortex-M4F at n = 15, 30 and 60), rounded up. The mirror: generator/reference/qp.py
 * work_charges.
 */
#define NMPC_RT_QCQP_WORK_QP 16         /* H = L_H L_H', z0 = -H^-1 g, J = L_H^-T */
#define NMPC_RT_QCQP_WORK_RESUME 3      /* a resumed QP's z0 = -J J' g (qcqp_resume) */
#define NMPC_RT_QCQP_WORK_HESSIAN 6     /* H + 2 lam Lq'Lq */
#define NMPC_RT_QCQP_WORK_WARM_START 2  /* per warm-start constraint */
#define NMPC_RT_QCQP_WORK_ITERATION 6   /* an active-set iteration */
#define NMPC_RT_QCQP_WORK_MODEL 20      /* M, K, the prediction and the model's solution */
#define NMPC_RT_QCQP_WORK_CHANGE 20     /* a held or released constraint, its new prediction */
#define NMPC_RT_QCQP_WORK_REFERENCE_N 16 /* the size the constants above were fitted at */
#define NMPC_RT_QCQP_WORK_REFERENCE_P 6

/* The charges of a search on a QP of n variables with a p-row ellipsoid. */
typedef struct {
    int qp, resume, hessian, warm_start, iteration, model, change;
} NMPC_RT(qcqp_work);

void NMPC_RT(qcqp_work_charges)(int n, int p, NMPC_RT(qcqp_work) *charges);

#define NMPC_RT_QCQP_UNLIMITED_WORK (1 << 30) /* max_work of a search without a work budget */

typedef struct {
    int p;                  /* rows of Lq, 1 <= p <= NMPC_RT_QCQP_PMAX */
    const nmpc_rt_real *Lq; /* p x n, row-major */
    const nmpc_rt_real *cq; /* p */
    nmpc_rt_real r2;        /* > 0 */
    int ldl;                /* row stride of Lq: 0 (= n) or >= n */
    const nmpc_rt_real *Lq_w; /* Lq T (stride ldl) with the QP's change of variables T
                                 (qp.h), formed in w like H_w; NULL without one */
} NMPC_RT(qcqp_ellipsoid);

/* The limits of a search (qcqp_solve, qcqp_relaxed_after_hard). */
typedef struct {
    nmpc_rt_real lam_max;     /* > 0: the multiplier's cap (soft constraint, see above);
                                 NMPC_RT_QP_INF: hard */
    int max_iterations;       /* active-set iterations summed over the search's QPs, >= 0 */
    int max_multiplier_steps; /* lam values tried after lam_start, >= 0 */
    int max_work;             /* work units (NMPC_RT_QCQP_WORK_*), >= 0; a search without a
                                 work budget: NMPC_RT_QCQP_UNLIMITED_WORK */
    nmpc_rt_real tolerance;   /* the relative band of h (above), in (0, 1) */
} NMPC_RT(qcqp_limits);

typedef struct {
    int status;           /* NMPC_RT_QP_*, NMPC_RT_QCQP_INEXACT or NMPC_RT_QCQP_PENALIZED */
    nmpc_rt_real lam;     /* the multiplier of the quadratic constraint, >= 0 */
    nmpc_rt_real h;       /* ||Lq z + cq||^2 - r2 at the returned z */
    int multiplier_steps; /* lam values tried after the first (the last one possibly by
                             the residual model alone, without a QP) */
    int iterations;       /* active-set iterations summed over all QPs */
    int work;             /* work units charged (NMPC_RT_QCQP_WORK_*) */
    int resumable;        /* 1: stopped by a QP's iteration limit, its factors kept in the
                             workspace: qcqp_solve with resume = 1 can continue it */
    NMPC_RT(qp_result) qp; /* the QP at the returned lam: z, multipliers, active set (its
                              iterations: those of that QP, 0 if the model gave it) */
} NMPC_RT(qcqp_result);

/* Workspace (owned by the caller; no initialization needed; fields internal). The QP at
   lam > 0 gets H + 2 lam Lq'Lq formed directly in qp.Jt (qp_solve_prepared). */
typedef struct {
    NMPC_RT(qp_workspace) qp;
    nmpc_rt_real g_lam[NMPC_RT_QP_NMAX];                    /* g + 2 lam Lq'cq */
    nmpc_rt_real Ltc[NMPC_RT_QP_NMAX];                      /* Lq'cq */
    nmpc_rt_real residual[NMPC_RT_QCQP_PMAX];               /* Lq z + cq */
    nmpc_rt_real M[NMPC_RT_QCQP_PMAX * NMPC_RT_QP_NMAX];    /* Lq J2 (residual model) */
    nmpc_rt_real K[NMPC_RT_QCQP_PMAX * NMPC_RT_QCQP_PMAX];  /* M M' */
    nmpc_rt_real model_factor[NMPC_RT_QCQP_PMAX * NMPC_RT_QCQP_PMAX]; /* chol(I + 2 mu K) */
    nmpc_rt_real model_w[NMPC_RT_QCQP_PMAX];
    nmpc_rt_real model_t[NMPC_RT_QCQP_PMAX];
    nmpc_rt_real model_mu;                                  /* mu of the last prediction */
    nmpc_rt_real model_z[NMPC_RT_QP_NMAX];                  /* z at lam_c + mu (model) */
    nmpc_rt_real model_u[NMPC_RT_QP_NMAX];                  /* active multipliers there */
    nmpc_rt_real model_v[NMPC_RT_QP_NMAX];                  /* Lq'w */
    nmpc_rt_real held_z[NMPC_RT_QP_NMAX]; /* z_c of a set changed by qp_hold, qp_release */
    NMPC_RT(qp_result) trial; /* the QP at the current lam (the smallest feasible lam's
                                 QP so far is kept in the caller's result->qp) */
    NMPC_RT(qp_result) first; /* a hard search's QP at lam_start, kept once it goes on */
    nmpc_rt_real first_lam, first_h;
    int first_work; /* the work charged for it */
    int first_kept;
} NMPC_RT(qcqp_workspace);

/*
 * Solves the QCQP within the limits (above). lam_start >= 0 is the first lam tried (0, or the
 * previous controller step's lam to save steps); warm_start (may be NULL) is the working set
 * of its QP. Returns result->status. result->qp is
 * written during the search (warm_start is read before that, so it may point into it).
 *
 * resume = 1 continues a search whose result was resumable (MAX_ITERATIONS in a QP), with
 * the workspace untouched since, on the same H, A, Lq and lam_max but a new g, new bounds and
 * a new cq (the next sample's subproblem on the same linearization, docs/method.md §8.11):
 * lam_start must be that result's lam; the first QP resumes the stopped one (qp_resume: no
 * new factorization, no warm start; warm_start is not read), charged
 * NMPC_RT_QCQP_WORK_RESUME, and the search goes on as from a fresh start.
 */
int NMPC_RT(qcqp_solve)(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                        const NMPC_RT(qcqp_ellipsoid) *ellipsoid,
                        const NMPC_RT(qp_working_set) *warm_start, nmpc_rt_real lam_start,
                        const NMPC_RT(qcqp_limits) *limits, int resume,
                        NMPC_RT(qcqp_result) *result);

/*
 * The soft search (lam_max < INF) with no multiplier step that follows a hard qcqp_solve of
 * the same qp and ellipsoid, started from the same warm start and lam_start, which did not
 * end at its first QP: its only QP is that first QP, so this writes the result qcqp_solve
 * would (bit for bit) without solving it again, and returns 1. Returns 0 and writes nothing
 * when that does not apply (lam_start > lam_max, max_multiplier_steps > 0, or the QP took
 * more than max_iterations iterations or its work more than max_work): call qcqp_solve
 * then. The result reports the work qcqp_solve would have charged.
 */
int NMPC_RT(qcqp_relaxed_after_hard)(NMPC_RT(qcqp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                                     const NMPC_RT(qcqp_ellipsoid) *ellipsoid,
                                     const NMPC_RT(qcqp_limits) *limits,
                                     NMPC_RT(qcqp_result) *result);

#endif /* NMPC_RT_QCQP_H */
