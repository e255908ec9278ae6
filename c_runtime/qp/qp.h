/*
 * qp.h: dense strictly convex QP by the dual active-set method of Goldfarb and Idnani
 * (D. Goldfarb, A. Idnani, "A numerically stable dual method for solving strictly convex
 * quadratic programs", Math. Programming 27, 1983), with a warm start from a working set.
 *
 *     minimize    1/2 z'Hz + g'z
 *     subject to  lbA <= A z <= ubA    (m general rows)
 *                 lb  <=   z <= ub     (n bounds)
 *
 * H (n x n) is symmetric positive definite (only its lower triangle is read), A is m x n;
 * both are dense and row-major, with the row strides ldh and lda (0: n, contiguous), so
 * that a problem can live inside the arrays of a larger one. A bound whose
 * magnitude is >= NMPC_RT_QP_INF (+-INFINITY included) is absent. lbA = ubA (lb = ub) makes
 * an equality. A two-sided constraint has at most one side active.
 *
 * Row extents (row_end, may be NULL: every row is full): row c of A is zero from column
 * row_end[c] on (0 <= row_end[c] <= n), and the solver never reads those entries; every
 * product with a row (A z, J'a_c, ||a_c||_1) stops there. Dropping exact zeros at the end of
 * a sum leaves every result bit-identical to the full rows' (the sums of linalg.h start at
 * +0 and, rounding to nearest without flush-to-zero, never become -0, so adding a +-0
 * product changes nothing), as long as z and J are finite. The condensed RTI rows are zero
 * on the later stages' torques.
 *
 * A change of variables (T not NULL): where H is ill conditioned but the Hessian in other
 * coordinates w, z = T w, is not, the caller forms H_w = T'HT in w directly (from factors in
 * w, so that H's rounding never enters it) and the solver factors H_w = U_w U_w' and works
 * with J = T U_w^-T (J J' = H^-1) instead of L_H^-T: the rounding of the factor then follows
 * cond(H_w), not cond(H). Everything else (g, rows, bounds, z, multipliers, working sets)
 * stays in z; H itself is not read (qp->H may be NULL): qcqp.c's estimates take H_w (the
 * objective of z through T w = z, lam's scale and the objective's bound in w, qcqp.c).
 * qp_solve_prepared then expects the Hessian in w in ws->Jt. T is lower triangular (its
 * strict upper triangle is never read). H_w is factored in reversed order, H_w = U_w U_w'
 * with U_w upper triangular (the Cholesky factor of H_w with rows and columns reversed,
 * reversed back), and J = T U_w^-T: T and U_w^-T are both lower triangular, so J' is upper
 * triangular, and the Givens rotations and products with its rows skip their leading zeros
 * (below). J' = U_w^-1 T' is formed column by column by forward substitution with the
 * reversed factor (U_w^-1 itself is never formed).
 *
 * Leading zeros of J' (ws->row_start, with a change of variables only: ws->structured):
 * row k of Jt is exactly zero before column row_start[k] (k as formed). A rotation of two
 * rows starts at the smaller of their starts, which both rows then take; every product with
 * a row of Jt starts at its start. Leaving out exact zeros this way gives the numbers of the
 * full rows, to the last bit (as with row_end).
 *
 * Constraint numbering (working sets, multipliers): constraint c in [0, m) is row c of A,
 * constraint m + i is the bound on z_i. Sides: NMPC_RT_QP_LOWER (-1), NMPC_RT_QP_UPPER (+1).
 *
 * Multipliers (sign convention): stationarity reads
 *     H z + g = A' y_rows + y_bounds,
 * so y > 0 on an active lower side, y < 0 on an active upper side, y = 0 when inactive.
 *
 * Iterations: one iteration is one change of the active set (a constraint added by a full
 * step, or dropped by a partial or a dual step), including the drops of the warm start.
 * max_iterations bounds them, so the worst-case time is known.
 *
 * The numpy mirror generator/reference/qp.py performs the same operations in the same order.
 */
#ifndef NMPC_RT_QP_H
#define NMPC_RT_QP_H

#include "nmpc_rt.h"

#define NMPC_RT_QP_LOWER (-1)
#define NMPC_RT_QP_UPPER 1

/* Statuses of qp_solve and qcqp_solve (one code space). */
#define NMPC_RT_QP_SOLVED 0                /* KKT point found: z is the solution */
#define NMPC_RT_QP_MAX_ITERATIONS 1        /* limit hit: z is the last (dual feasible) iterate */
#define NMPC_RT_QP_INFEASIBLE 2            /* the constraints have no common point */
#define NMPC_RT_QP_NOT_POSITIVE_DEFINITE 3 /* H is not (numerically) positive definite */
#define NMPC_RT_QCQP_INEXACT 4             /* qcqp only: best feasible iterate, see qcqp.h */
#define NMPC_RT_QCQP_PENALIZED 5           /* qcqp only: lam = lam_max, h > 0 (soft), qcqp.h */
#define NMPC_RT_QP_INVALID_INPUT (-1)      /* bad dimensions, NULL, bad warm start */

/* The problem: pointers to caller-owned data, never written. */
typedef struct {
    int n;                   /* variables, 1 <= n <= NMPC_RT_QP_NMAX */
    int m;                   /* general rows, 0 <= m <= NMPC_RT_QP_MMAX */
    const nmpc_rt_real *H;   /* n x n, symmetric positive definite (not read, may be NULL,
                                with T) */
    const nmpc_rt_real *g;   /* n */
    const nmpc_rt_real *A;   /* m x n (may be NULL when m = 0) */
    const nmpc_rt_real *lbA; /* m */
    const nmpc_rt_real *ubA; /* m */
    const nmpc_rt_real *lb;  /* n */
    const nmpc_rt_real *ub;  /* n */
    int ldh;                 /* row stride of H: 0 (= n) or >= n */
    int lda;                 /* row stride of A: 0 (= n) or >= n */
    const int *row_end;      /* m row extents, or NULL (full rows): see above */
    const nmpc_rt_real *T;   /* n x n lower triangular change of variables z = T w, or
                                NULL (none): above */
    const nmpc_rt_real *H_w; /* n x n, T'HT (row stride ldh, lower triangle read) */
    int ldt;                 /* row stride of T: 0 (= n) or >= n */
} NMPC_RT(qp_problem);

/* The row stride ld of an n-column matrix (0: n). */
#define NMPC_RT_QP_STRIDE(ld, n) ((ld) > 0 ? (ld) : (n))

/* An ordered working set: constraint[k] (numbering above) is active on side[k]. */
typedef struct {
    int size; /* 0 <= size <= n */
    int constraint[NMPC_RT_QP_NMAX];
    int side[NMPC_RT_QP_NMAX];
} NMPC_RT(qp_working_set);

typedef struct {
    int status;
    int iterations;
    nmpc_rt_real z[NMPC_RT_QP_NMAX];
    nmpc_rt_real y_rows[NMPC_RT_QP_MMAX];
    nmpc_rt_real y_bounds[NMPC_RT_QP_NMAX];
    NMPC_RT(qp_working_set) active; /* the final active set, in the order it was built */
} NMPC_RT(qp_result);

/*
 * Workspace (owned by the caller, e.g. static; no initialization needed). The fields are
 * internal; qcqp.c reads the factorization of the last solve (Jt, inverted, q) for its
 * Newton step.
 */
typedef struct {
    /* Jt = J' with J = L_H^-T Q (H = L_H L_H', L_H its Cholesky factor): rows 0..q-1 of Jt
       span the active normals' part, rows q..n-1 the null space, in the metric of H
       (Goldfarb-Idnani's J). Formed when a constraint first enters: until then
       (inverted = 0, q = 0) Jt holds L_H (lower triangle), and J = L_H^-T is implied. */
    nmpc_rt_real Jt[NMPC_RT_QP_NMAX * NMPC_RT_QP_NMAX];
    int inverted;
    int row_start[NMPC_RT_QP_NMAX]; /* row k of Jt is zero before column row_start[k] */
    int structured; /* row_start is kept (a change of variables); else every row is full */
    /* R: q x q upper triangular, J' N = [R; 0] for the active normals N (stride NMAX). */
    nmpc_rt_real R[NMPC_RT_QP_NMAX * NMPC_RT_QP_NMAX];
    nmpc_rt_real d[NMPC_RT_QP_NMAX];    /* J' n_p */
    nmpc_rt_real step[NMPC_RT_QP_NMAX]; /* primal step direction J2 d2 */
    nmpc_rt_real r[NMPC_RT_QP_NMAX];    /* dual step direction R^-1 d1 */
    nmpc_rt_real u[NMPC_RT_QP_NMAX];           /* multipliers of the active set */
    nmpc_rt_real normal_norm[NMPC_RT_QP_NMAX]; /* ||n_j||_{H^-1} of each active constraint */
    nmpc_rt_real row_norm1[NMPC_RT_QP_MMAX];   /* ||a_i||_1 */
    nmpc_rt_real z0[NMPC_RT_QP_NMAX];          /* unconstrained minimizer -H^-1 g */
    nmpc_rt_real row_value[NMPC_RT_QP_MMAX];   /* A z */
    nmpc_rt_real work[NMPC_RT_QP_NMAX];        /* scratch (linear algebra, qcqp.c's model) */
    int is_active[NMPC_RT_QP_MMAX + NMPC_RT_QP_NMAX];
    NMPC_RT(qp_working_set) warm;              /* copy of the warm start (may alias result) */
    int q;                                     /* size of the active set */
    int active_constraint[NMPC_RT_QP_NMAX];
    int active_side[NMPC_RT_QP_NMAX];
} NMPC_RT(qp_workspace);

/*
 * Solves the QP. warm_start (may be NULL, may point into *result) is an ordered working
 * set, typically the previous solution's result->active: its constraints are factored in
 * order (linearly dependent ones and absent bounds are skipped), the equality-constrained
 * solution on them is computed, and constraints with negative multipliers are dropped (the
 * most negative first) until the point is dual feasible; then the usual iterations follow.
 * Returns result->status. On NOT_POSITIVE_DEFINITE and INVALID_INPUT, z is zero and the
 * active set empty.
 */
int NMPC_RT(qp_solve)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                      const NMPC_RT(qp_working_set) *warm_start, int max_iterations,
                      NMPC_RT(qp_result) *result);

/*
 * Internal, for qcqp.c: qp_solve with the Hessian already in ws->Jt (its lower triangle,
 * row stride NMPC_RT_QP_NMAX, the strict upper triangle zero) instead of read from qp->H.
 */
int NMPC_RT(qp_solve_prepared)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                               const NMPC_RT(qp_working_set) *warm_start, int max_iterations,
                               NMPC_RT(qp_result) *result);

/*
 * Internal, for qcqp.c: qp_solve of the problem whose Hessian is qp's plus scale^2 U'U (U:
 * p x n, row stride ldu; with a change of variables, in w: H_w + scale^2 U'U), factored by p
 * rank-one updates of the factor of H (H_w), never formed (linalg.h cholesky_update).
 */
int NMPC_RT(qp_solve_updated)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                              const nmpc_rt_real *U, int p, int ldu, nmpc_rt_real scale,
                              const NMPC_RT(qp_working_set) *warm_start, int max_iterations,
                              NMPC_RT(qp_result) *result);

/*
 * Continues the last solve in ws (its status MAX_ITERATIONS) on a problem with the same n,
 * m, H and A but a new g and new bounds (the next sample's QP on the same linearization):
 * the factors and the working set of that solve stay, z0 = -H^-1 g is formed from them, the
 * working set's multipliers for the new bounds follow, constraints with negative ones are
 * dropped (iterations) and the usual iterations go on. H is not read.
 */
int NMPC_RT(qp_resume)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                       int max_iterations, NMPC_RT(qp_result) *result);

/*
 * Internal, for qcqp.c: constraint c (side; inactive) joins the working set of the last
 * solve in ws, at that solve's Hessian, without a new solve: the full Goldfarb-Idnani step
 * from z (a point of the current working set) onto it, written to z_held (the
 * equality-constrained minimizer of the enlarged set), the active multipliers updated and c's
 * set to the step length; no constraint is dropped, so a multiplier may be negative. Returns
 * 0 (nothing changed) if c depends on the active normals. companion (rows x n - q, leading
 * dimension ldc; 0 with rows = 0 for none): a matrix whose column k - q is a linear function
 * of row k of ws->Jt, for k = q..n-1 (q before the hold); its columns are rotated with those
 * rows, so that after the hold column k - q belongs to row k again (column 0 to the new
 * J1 row q).
 */
int NMPC_RT(qp_hold)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int c, int side,
                     const nmpc_rt_real *z, nmpc_rt_real *z_held, nmpc_rt_real *companion,
                     int ldc, int rows);

/*
 * Internal, for qcqp.c: the active constraint at position l leaves the working set of the
 * last solve in ws, at that solve's Hessian, without a new solve (the mirror of qp_hold): its
 * column leaves the factors (Goldfarb-Idnani's drop), z (the equality-constrained minimizer
 * of the current set, multipliers u) moves to that of the reduced set,
 * z - u_l J2 J2' n_l, written to z_released (which may be z), and the remaining multipliers
 * to u + u_l R^-1 J1' n_l (J, R after the drop; n_l the constraint's normal on its side).
 * They may be negative, and the point may violate the constraint that left.
 */
void NMPC_RT(qp_release)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int l,
                         const nmpc_rt_real *z, nmpc_rt_real *z_released);

/*
 * Internal, for qcqp.c: the solver's step 1 at a point z for the active set of the last
 * solve in ws (same problem rows and bounds): the most violated inactive constraint, or -1.
 */
int NMPC_RT(qp_most_violated)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                              const nmpc_rt_real *z, int *side, nmpc_rt_real *violation);

/* A static string describing a status of qp_solve or qcqp_solve. */
const char *NMPC_RT(qp_status_message)(int status);

#endif /* NMPC_RT_QP_H */
