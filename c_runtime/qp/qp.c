/*
 * qp.c: Goldfarb-Idnani dual active-set QP (see qp.h). Notation of the paper:
 *   constraints n_i'z >= b_i (a lower side: n = a, b = lb; an upper side: n = -a, b = -ub),
 *   H = L_H L_H' (L_H: the Cholesky factor of H), J = L_H^-T Q with L_H^-1 N = Q [R; 0]
 *   for the active normals N, J = [J1 J2].
 *   Then H^-1 = J J', the primal step direction for a new constraint p is
 *   z = J2 J2' n_p and the dual step direction is r = R^-1 J1' n_p.
 * Jt = J' is stored so that the rotations and products work on contiguous rows.
 * The numpy mirror generator/reference/qp.py follows this file step by step.
 */
#include "qp.h"

#include "linalg.h"

#define NMPC_RT_QP_ZERO NMPC_RT_LITERAL(0.0)
#define NMPC_RT_QP_ONE NMPC_RT_LITERAL(1.0)

/* sum |x_i|, with the even and odd partial sums of nmpc_rt_dot */
static nmpc_rt_real abs_sum(int n, const nmpc_rt_real *x)
{
    nmpc_rt_real even = NMPC_RT_QP_ZERO, odd = NMPC_RT_QP_ZERO;
    int i;
    for (i = 0; i + 1 < n; i += 2) {
        even += NMPC_RT_FABS(x[i]);
        odd += NMPC_RT_FABS(x[i + 1]);
    }
    if (i < n) {
        even += NMPC_RT_FABS(x[i]);
    }
    return even + odd;
}

static int bound_present(nmpc_rt_real b)
{
    return NMPC_RT_FABS(b) < NMPC_RT_QP_INF;
}

/* The bound of constraint c on its given side, as the problem stores it. */
static nmpc_rt_real side_bound(const NMPC_RT(qp_problem) *qp, int c, int side)
{
    if (c < qp->m) {
        return side == NMPC_RT_QP_LOWER ? qp->lbA[c] : qp->ubA[c];
    }
    return side == NMPC_RT_QP_LOWER ? qp->lb[c - qp->m] : qp->ub[c - qp->m];
}

/* Row c of A, and its length: the columns before its structural zeros (qp.h row_end). */
static const nmpc_rt_real *row_of(const NMPC_RT(qp_problem) *qp, int c)
{
    return qp->A + c * NMPC_RT_QP_STRIDE(qp->lda, qp->n);
}

static int row_length(const NMPC_RT(qp_problem) *qp, int c)
{
    return qp->row_end != 0 ? qp->row_end[c] : qp->n;
}

/* a_c'z for a row (z_i for a bound). */
static nmpc_rt_real constraint_value(const NMPC_RT(qp_problem) *qp, int c, const nmpc_rt_real *z)
{
    if (c < qp->m) {
        return nmpc_rt_dot(row_length(qp, c), row_of(qp, c), z);
    }
    return z[c - qp->m];
}

/* Violation b - n'z of constraint c on its side: lb - a'z (lower) or a'z - ub (upper). */
static nmpc_rt_real side_violation(const NMPC_RT(qp_problem) *qp, int c, int side,
                                   const nmpc_rt_real *z)
{
    const nmpc_rt_real value = constraint_value(qp, c, z);
    const nmpc_rt_real bound = side_bound(qp, c, side);
    return side == NMPC_RT_QP_LOWER ? bound - value : value - bound;
}

/* J = L_H^-T, formed in place (Jt = L_H^-1) the first time a constraint needs it. */
static void form_J(NMPC_RT(qp_workspace) *ws, int n)
{
    if (!ws->inverted) {
        NMPC_RT(lower_inverse)(n, ws->Jt, NMPC_RT_QP_NMAX, ws->work);
        ws->inverted = 1;
    }
}

/* Rows a and b of Jt are rotated together: both start at the smaller of their starts
   (qp.h row_start), which is returned. */
static int rotation_start(NMPC_RT(qp_workspace) *ws, int a, int b)
{
    const int start = ws->row_start[a] < ws->row_start[b] ? ws->row_start[a] : ws->row_start[b];
    ws->row_start[a] = start;
    ws->row_start[b] = start;
    return start;
}

/* y = Jt x over the first `length` columns, each row from its start (two rows per pass
   where their starts agree, summed as matvec sums them: the same numbers as matvec). */
static void rows_times(const NMPC_RT(qp_workspace) *ws, int n, int length,
                       const nmpc_rt_real *x, nmpc_rt_real *y)
{
    int k;
    for (k = 0; k < n; ++k) {
        const int start = ws->row_start[k];
        const nmpc_rt_real *row = ws->Jt + k * NMPC_RT_QP_NMAX + start;
        if (start >= length) {
            y[k] = NMPC_RT_QP_ZERO;
        } else if (k + 1 < n && ws->row_start[k + 1] == start) {
            nmpc_rt_dot2(length - start, row, row + NMPC_RT_QP_NMAX, x + start, y + k, y + k + 1);
            ++k;
        } else {
            y[k] = nmpc_rt_dot(length - start, row, x + start);
        }
    }
}

/* y += sum_{first <= k < last} a_k (row k of Jt), each row from its start (whole rows
   without a structure: the branch stays out of the loop). */
static void rows_axpy(const NMPC_RT(qp_workspace) *ws, int n, int first, int last,
                      const nmpc_rt_real *a, nmpc_rt_real *y)
{
    int k;
    if (ws->structured) {
        for (k = first; k < last; ++k) {
            const int start = ws->row_start[k];
            nmpc_rt_axpy(n - start, a[k], ws->Jt + k * NMPC_RT_QP_NMAX + start, y + start);
        }
    } else {
        for (k = first; k < last; ++k) {
            nmpc_rt_axpy(n, a[k], ws->Jt + k * NMPC_RT_QP_NMAX, y);
        }
    }
}

/* step = J2 d2 = sum_{k >= q} d_k (row k of Jt): the primal step direction. */
static void null_space_step(NMPC_RT(qp_workspace) *ws, int n, int q)
{
    int k;
    for (k = 0; k < n; ++k) {
        ws->step[k] = NMPC_RT_QP_ZERO;
    }
    rows_axpy(ws, n, q, n, ws->d, ws->step);
}

/* d = J' n for the normal n of constraint c on its side (n = a or -a). */
static void transformed_normal(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                               int c, int side, nmpc_rt_real *d)
{
    const int n = qp->n;
    int k;
    form_J(ws, n);
    if (c < qp->m) {
        if (ws->structured) {
            rows_times(ws, n, row_length(qp, c), row_of(qp, c), d);
        } else {
            NMPC_RT(matvec)(n, row_length(qp, c), ws->Jt, NMPC_RT_QP_NMAX, row_of(qp, c), d);
        }
    } else {
        for (k = 0; k < n; ++k) {
            d[k] = ws->Jt[k * NMPC_RT_QP_NMAX + (c - qp->m)];
        }
    }
    if (side == NMPC_RT_QP_UPPER) {
        for (k = 0; k < n; ++k) {
            d[k] = -d[k];
        }
    }
}

/* The Givens rotation (cs, sn) of (d[k - 1], d[k]) to (h, 0), applied to them. */
static void zeroing_rotation(nmpc_rt_real *d, int k, nmpc_rt_real *cs, nmpc_rt_real *sn)
{
    const nmpc_rt_real h = nmpc_rt_givens_norm(d[k - 1], d[k]);
    *cs = d[k - 1] / h;
    *sn = d[k] / h;
    d[k - 1] = h;
    d[k] = NMPC_RT_QP_ZERO;
}

/* The companion's columns `column` and `column` + 1 rotated like their rows of Jt. */
static void rotate_companion(nmpc_rt_real *companion, int ldc, int rows, int column,
                             nmpc_rt_real cs, nmpc_rt_real sn)
{
    int a;
    for (a = 0; a < rows; ++a) {
        nmpc_rt_real *row = companion + a * ldc + column;
        const nmpc_rt_real x = row[0];
        const nmpc_rt_real y = row[1];
        row[0] = cs * x + sn * y;
        row[1] = cs * y - sn * x;
    }
}

/*
 * Adds the constraint whose transformed normal is d = J'n_p (Goldfarb-Idnani's update of
 * J and R): Givens rotations from the bottom zero d[q+1..n-1] (applied to the rows of Jt),
 * then column q of R is d[0..q]. A companion (rows x n - q, leading dimension ldc; 0 for
 * none) has a column per row q..n-1 of Jt, a linear function of it (column k - q for row
 * k), and is rotated with them.
 */
static void add_constraint(NMPC_RT(qp_workspace) *ws, int n, int c, int side,
                           nmpc_rt_real normal_norm, nmpc_rt_real multiplier,
                           nmpc_rt_real *companion, int ldc, int rows)
{
    nmpc_rt_real *d = ws->d;
    const int q = ws->q;
    const int structured = ws->structured; /* one loop each: no test per rotation */
    int k;
    for (k = n - 1; k > q && structured; --k) {
        if (d[k] != NMPC_RT_QP_ZERO) {
            nmpc_rt_real cs, sn;
            const int start = rotation_start(ws, k - 1, k);
            zeroing_rotation(d, k, &cs, &sn);
            nmpc_rt_rotate(n - start, cs, sn, ws->Jt + (k - 1) * NMPC_RT_QP_NMAX + start,
                           ws->Jt + k * NMPC_RT_QP_NMAX + start);
            rotate_companion(companion, ldc, rows, k - 1 - q, cs, sn);
        }
    }
    for (k = n - 1; k > q && !structured; --k) {
        if (d[k] != NMPC_RT_QP_ZERO) {
            nmpc_rt_real cs, sn;
            zeroing_rotation(d, k, &cs, &sn);
            nmpc_rt_rotate(n, cs, sn, ws->Jt + (k - 1) * NMPC_RT_QP_NMAX,
                           ws->Jt + k * NMPC_RT_QP_NMAX);
            rotate_companion(companion, ldc, rows, k - 1 - q, cs, sn);
        }
    }
    for (k = 0; k <= q; ++k) {
        ws->R[k * NMPC_RT_QP_NMAX + q] = d[k];
    }
    ws->active_constraint[q] = c;
    ws->active_side[q] = side;
    ws->normal_norm[q] = normal_norm;
    ws->u[q] = multiplier;
    ws->is_active[c] = side;
    ws->q = q + 1;
}

/*
 * Drops the active constraint at position l: its column leaves R, and Givens rotations on
 * rows j, j+1 (of R and of Jt) restore the triangular form of the Hessenberg remainder.
 */
static void drop_constraint(NMPC_RT(qp_workspace) *ws, int n, int l)
{
    const int q = ws->q;
    nmpc_rt_real *R = ws->R;
    int i, j, k;
    ws->is_active[ws->active_constraint[l]] = 0;
    for (j = l; j < q - 1; ++j) {
        for (i = 0; i <= j + 1; ++i) {
            R[i * NMPC_RT_QP_NMAX + j] = R[i * NMPC_RT_QP_NMAX + j + 1];
        }
        ws->active_constraint[j] = ws->active_constraint[j + 1];
        ws->active_side[j] = ws->active_side[j + 1];
        ws->normal_norm[j] = ws->normal_norm[j + 1];
        ws->u[j] = ws->u[j + 1];
    }
    for (j = l; j < q - 1; ++j) {
        nmpc_rt_real *rowj = R + j * NMPC_RT_QP_NMAX;
        nmpc_rt_real *rowj1 = rowj + NMPC_RT_QP_NMAX;
        const nmpc_rt_real a = rowj[j];
        const nmpc_rt_real b = rowj1[j];
        if (b != NMPC_RT_QP_ZERO) {
            const nmpc_rt_real h = nmpc_rt_givens_norm(a, b);
            const nmpc_rt_real cs = a / h;
            const nmpc_rt_real sn = b / h;
            rowj[j] = h;
            rowj1[j] = NMPC_RT_QP_ZERO;
            for (k = j + 1; k < q - 1; ++k) {
                const nmpc_rt_real x = rowj[k];
                const nmpc_rt_real y = rowj1[k];
                rowj[k] = cs * x + sn * y;
                rowj1[k] = cs * y - sn * x;
            }
            if (ws->structured) {
                const int start = rotation_start(ws, j, j + 1);
                nmpc_rt_rotate(n - start, cs, sn, ws->Jt + j * NMPC_RT_QP_NMAX + start,
                               ws->Jt + (j + 1) * NMPC_RT_QP_NMAX + start);
            } else {
                nmpc_rt_rotate(n, cs, sn, ws->Jt + j * NMPC_RT_QP_NMAX,
                               ws->Jt + (j + 1) * NMPC_RT_QP_NMAX);
            }
        }
    }
    ws->q = q - 1;
}

/* z = z0 + J1 v (v = R^-T e, in ws->r): the equality-constrained minimizer on the active set. */
static void equality_point(const NMPC_RT(qp_workspace) *ws, int n, nmpc_rt_real *z)
{
    int k;
    for (k = 0; k < n; ++k) {
        z[k] = ws->z0[k];
    }
    if (ws->structured) {
        rows_axpy(ws, n, 0, ws->q, ws->r, z);
        return;
    }
    for (k = 0; k < ws->q; ++k) {
        nmpc_rt_axpy(n, ws->r[k], ws->Jt + k * NMPC_RT_QP_NMAX, z);
    }
}

/*
 * Drops the most negative multiplier of the equality-constrained problem on the working set
 * until all are >= 0. Leaves z and the multipliers u of a dual feasible point (the starting
 * point of the Goldfarb-Idnani iterations). Returns 0, or 1 if the iteration limit stopped
 * the drops.
 */
static int dual_feasible_start(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                               int max_iterations, int *iterations, nmpc_rt_real *z)
{
    const int n = qp->n;
    int k;
    for (;;) {
        int l = -1;
        nmpc_rt_real most_negative = NMPC_RT_QP_ZERO;
        /* e = b_W - N'z0 in r, then v = R^-T e (kept in r) and u = R^-1 v. */
        for (k = 0; k < ws->q; ++k) {
            ws->r[k] = side_violation(qp, ws->active_constraint[k], ws->active_side[k], ws->z0);
        }
        NMPC_RT(upper_transposed_solve)(ws->q, ws->R, NMPC_RT_QP_NMAX, ws->r);
        for (k = 0; k < ws->q; ++k) {
            ws->u[k] = ws->r[k];
        }
        NMPC_RT(upper_solve)(ws->q, ws->R, NMPC_RT_QP_NMAX, ws->u);
        for (k = 0; k < ws->q; ++k) {
            if (ws->u[k] < most_negative) {
                most_negative = ws->u[k];
                l = k;
            }
        }
        if (l < 0) {
            break;
        }
        if (*iterations >= max_iterations) {
            equality_point(ws, n, z);
            return 1;
        }
        drop_constraint(ws, n, l);
        ++*iterations;
    }
    equality_point(ws, n, z);
    return 0;
}

/*
 * Warm start: factor the given working set in order (skipping absent bounds, repeated and
 * linearly dependent constraints); dual_feasible_start follows.
 */
static void add_warm_start(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp)
{
    const int n = qp->n;
    int k;
    for (k = 0; k < ws->warm.size; ++k) {
        const int c = ws->warm.constraint[k];
        const int side = ws->warm.side[k];
        nmpc_rt_real dnorm2, d2norm2;
        if (ws->is_active[c] != 0 || !bound_present(side_bound(qp, c, side))) {
            continue;
        }
        transformed_normal(ws, qp, c, side, ws->d);
        dnorm2 = nmpc_rt_dot(n, ws->d, ws->d);
        d2norm2 = nmpc_rt_dot(n - ws->q, ws->d + ws->q, ws->d + ws->q);
        if (d2norm2 <= NMPC_RT_QP_DEP_TOL * NMPC_RT_QP_DEP_TOL * dnorm2) {
            continue;
        }
        add_constraint(ws, n, c, side, NMPC_RT_SQRT(dnorm2), NMPC_RT_QP_ZERO, 0, 0, 0);
    }
}

/* A z, two rows per pass over z where their lengths agree (summed as matvec sums them);
   not inlined, so that its registers stay out of the frame of most_violated (the stack
   bound of the QP's call chain). */
NMPC_RT_NOINLINE static void row_values(const NMPC_RT(qp_problem) *qp, const nmpc_rt_real *z,
                                        nmpc_rt_real *value)
{
    int c;
    for (c = 0; c + 1 < qp->m; c += 2) {
        const int length = row_length(qp, c);
        if (row_length(qp, c + 1) == length) {
            nmpc_rt_dot2(length, row_of(qp, c), row_of(qp, c + 1), z, value + c, value + c + 1);
        } else {
            value[c] = constraint_value(qp, c, z);
            value[c + 1] = constraint_value(qp, c + 1, z);
        }
    }
    if (c < qp->m) {
        value[c] = constraint_value(qp, c, z);
    }
}

/*
 * Constraint c (side) joins the working set of the current factorization, without a solve
 * (qp.h qp_hold): Goldfarb-Idnani's full step onto it from z, into z_held, with no drop.
 */
int NMPC_RT(qp_hold)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int c, int side,
                     const nmpc_rt_real *z, nmpc_rt_real *z_held, nmpc_rt_real *companion,
                     int ldc, int rows)
{
    const int n = qp->n, q = ws->q;
    nmpc_rt_real dnorm2, d2norm2, t;
    int k;
    transformed_normal(ws, qp, c, side, ws->d);
    dnorm2 = nmpc_rt_dot(n, ws->d, ws->d);
    d2norm2 = nmpc_rt_dot(n - q, ws->d + q, ws->d + q);
    if (d2norm2 <= NMPC_RT_QP_DEP_TOL * NMPC_RT_QP_DEP_TOL * dnorm2) {
        return 0;
    }
    for (k = 0; k < q; ++k) {
        ws->r[k] = ws->d[k];
    }
    NMPC_RT(upper_solve)(q, ws->R, NMPC_RT_QP_NMAX, ws->r);
    t = side_violation(qp, c, side, z) / d2norm2;
    for (k = 0; k < n; ++k) {
        z_held[k] = z[k];
    }
    null_space_step(ws, n, q);
    nmpc_rt_axpy(n, t, ws->step, z_held);
    for (k = 0; k < q; ++k) {
        ws->u[k] -= t * ws->r[k];
    }
    add_constraint(ws, n, c, side, NMPC_RT_SQRT(dnorm2), t, companion, ldc, rows);
    return 1;
}

/*
 * The active constraint at position l leaves the working set of the current factorization,
 * without a solve (qp.h qp_release): the mirror of qp_hold, from the point z of the current
 * set to the equality-constrained minimizer of the reduced one, into z_released.
 */
void NMPC_RT(qp_release)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int l,
                         const nmpc_rt_real *z, nmpc_rt_real *z_released)
{
    const int n = qp->n;
    const int c = ws->active_constraint[l], side = ws->active_side[l];
    const nmpc_rt_real u_l = ws->u[l];
    int k, q;
    drop_constraint(ws, n, l);
    q = ws->q;
    transformed_normal(ws, qp, c, side, ws->d);
    for (k = 0; k < q; ++k) {
        ws->r[k] = ws->d[k];
    }
    NMPC_RT(upper_solve)(q, ws->R, NMPC_RT_QP_NMAX, ws->r);
    for (k = 0; k < q; ++k) {
        ws->u[k] += u_l * ws->r[k];
    }
    for (k = 0; k < n; ++k) {
        z_released[k] = z[k];
    }
    null_space_step(ws, n, q);
    nmpc_rt_axpy(n, -u_l, ws->step, z_released);
}

/*
 * Goldfarb-Idnani step 1: the most violated inactive constraint (largest violation above
 * its tolerance; the first one on ties, rows before bounds, lower before upper side).
 * Returns its index or -1 if z is feasible; *side and *violation describe it.
 */
int NMPC_RT(qp_most_violated)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                              const nmpc_rt_real *z, int *side, nmpc_rt_real *violation)
{
    const int n = qp->n;
    nmpc_rt_real z_inf = NMPC_RT_QP_ZERO;
    nmpc_rt_real best = NMPC_RT_QP_ZERO;
    int chosen = -1;
    int c;
    for (c = 0; c < n; ++c) {
        const nmpc_rt_real a = NMPC_RT_FABS(z[c]);
        if (a > z_inf) {
            z_inf = a;
        }
    }
    if (qp->row_end != 0) {
        row_values(qp, z, ws->row_value);
    } else {
        NMPC_RT(matvec)(qp->m, n, qp->A, NMPC_RT_QP_STRIDE(qp->lda, n), z, ws->row_value);
    }
    for (c = 0; c < qp->m + n; ++c) {
        nmpc_rt_real value, scale, lower, upper;
        if (ws->is_active[c] != 0) {
            continue;
        }
        if (c < qp->m) {
            value = ws->row_value[c];
            scale = NMPC_RT_QP_ONE + ws->row_norm1[c] * z_inf;
            lower = qp->lbA[c];
            upper = qp->ubA[c];
        } else {
            value = z[c - qp->m];
            scale = NMPC_RT_QP_ONE + z_inf;
            lower = qp->lb[c - qp->m];
            upper = qp->ub[c - qp->m];
        }
        if (bound_present(lower)) {
            const nmpc_rt_real v = lower - value;
            if (v > NMPC_RT_QP_FEAS_TOL * (scale + NMPC_RT_FABS(lower)) && v > best) {
                best = v;
                chosen = c;
                *side = NMPC_RT_QP_LOWER;
            }
        }
        if (bound_present(upper)) {
            const nmpc_rt_real v = value - upper;
            if (v > NMPC_RT_QP_FEAS_TOL * (scale + NMPC_RT_FABS(upper)) && v > best) {
                best = v;
                chosen = c;
                *side = NMPC_RT_QP_UPPER;
            }
        }
    }
    *violation = best;
    return chosen;
}

static void write_result(const NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                         int status, int iterations, NMPC_RT(qp_result) *result)
{
    int k;
    for (k = 0; k < qp->m; ++k) {
        result->y_rows[k] = NMPC_RT_QP_ZERO;
    }
    for (k = 0; k < qp->n; ++k) {
        result->y_bounds[k] = NMPC_RT_QP_ZERO;
    }
    for (k = 0; k < ws->q; ++k) {
        const int c = ws->active_constraint[k];
        const nmpc_rt_real y = ws->active_side[k] == NMPC_RT_QP_LOWER ? ws->u[k] : -ws->u[k];
        if (c < qp->m) {
            result->y_rows[c] = y;
        } else {
            result->y_bounds[c - qp->m] = y;
        }
        result->active.constraint[k] = c;
        result->active.side[k] = ws->active_side[k];
    }
    result->active.size = ws->q;
    result->status = status;
    result->iterations = iterations;
}

static int fail(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int status,
                NMPC_RT(qp_result) *result)
{
    int k;
    ws->q = 0;
    for (k = 0; k < qp->n; ++k) {
        result->z[k] = NMPC_RT_QP_ZERO;
    }
    write_result(ws, qp, status, 0, result);
    return status;
}

static int valid_input(const NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                       const NMPC_RT(qp_working_set) *warm, int max_iterations,
                       const NMPC_RT(qp_result) *result)
{
    int k;
    if (ws == 0 || qp == 0 || result == 0 || max_iterations < 0) {
        return 0;
    }
    if (qp->n < 1 || qp->n > NMPC_RT_QP_NMAX || qp->m < 0 || qp->m > NMPC_RT_QP_MMAX) {
        return 0;
    }
    if ((qp->H == 0 && qp->T == 0) || qp->g == 0 || qp->lb == 0 || qp->ub == 0) {
        return 0;
    }
    if (qp->m > 0 && (qp->A == 0 || qp->lbA == 0 || qp->ubA == 0)) {
        return 0;
    }
    if (qp->ldh < 0 || (qp->ldh > 0 && qp->ldh < qp->n) || qp->lda < 0 ||
        (qp->lda > 0 && qp->lda < qp->n)) {
        return 0;
    }
    if (qp->T != 0 && (qp->H_w == 0 || qp->ldt < 0 || (qp->ldt > 0 && qp->ldt < qp->n))) {
        return 0;
    }
    for (k = 0; k < qp->m && qp->row_end != 0; ++k) {
        if (qp->row_end[k] < 0 || qp->row_end[k] > qp->n) {
            return 0;
        }
    }
    if (warm != 0) {
        if (warm->size < 0 || warm->size > qp->n) {
            return 0;
        }
        for (k = 0; k < warm->size; ++k) {
            if (warm->constraint[k] < 0 || warm->constraint[k] >= qp->m + qp->n ||
                (warm->side[k] != NMPC_RT_QP_LOWER && warm->side[k] != NMPC_RT_QP_UPPER)) {
                return 0;
            }
        }
    }
    return 1;
}

/* How solve starts: from H (qp_solve), from the Hessian already in ws->Jt
   (qp_solve_prepared), from H (H_w) with rank-one updates (qp_solve_updated), or from the
   factors and working set of the last solve (qp_resume). */
enum { FROM_H, PREPARED, UPDATED, RESUMED };

/* qp_solve_updated's rows: the Hessian is that of the problem plus scale^2 U'U. */
typedef struct {
    int p;
    const nmpc_rt_real *U;
    int ldu;
    nmpc_rt_real scale;
} hessian_update;

/* add_violated's result when its constraint joined the active set (the solve goes on);
   outside the statuses of qp.h. */
#define CONSTRAINT_ADDED (-2)

/* INVALID_INPUT, with z zero and the active set empty where the dimensions allow it. */
static int reject_input(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                        NMPC_RT(qp_result) *result)
{
    if (ws != 0 && qp != 0 && result != 0 && qp->n >= 1 && qp->n <= NMPC_RT_QP_NMAX &&
        qp->m >= 0 && qp->m <= NMPC_RT_QP_MMAX) {
        return fail(ws, qp, NMPC_RT_QP_INVALID_INPUT, result);
    }
    if (result != 0) {
        result->status = NMPC_RT_QP_INVALID_INPUT;
        result->iterations = 0;
        result->active.size = 0;
    }
    return NMPC_RT_QP_INVALID_INPUT;
}

/* A fresh working set: the warm start copied (it may alias result->active, so before
   anything is written), no constraint active. */
static void reset_working_set(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                              const NMPC_RT(qp_working_set) *warm_start_set)
{
    int c, k;
    ws->warm.size = warm_start_set != 0 ? warm_start_set->size : 0;
    for (k = 0; k < ws->warm.size; ++k) {
        ws->warm.constraint[k] = warm_start_set->constraint[k];
        ws->warm.side[k] = warm_start_set->side[k];
    }
    ws->q = 0;
    for (c = 0; c < qp->m + qp->n; ++c) {
        ws->is_active[c] = 0;
    }
}

/* Crossed bounds (lower > upper on a constraint): no common point. */
static int bounds_crossed(const NMPC_RT(qp_problem) *qp)
{
    int c;
    for (c = 0; c < qp->m + qp->n; ++c) {
        const nmpc_rt_real lower = side_bound(qp, c, NMPC_RT_QP_LOWER);
        const nmpc_rt_real upper = side_bound(qp, c, NMPC_RT_QP_UPPER);
        if (bound_present(lower) && bound_present(upper) && lower > upper) {
            return 1;
        }
    }
    return 0;
}

/* z0 = -H^-1 g = -J J' g from the factors: a resumed solve keeps them (the working set's
   multipliers follow in dual_feasible_start), a change of variables has just formed J. */
static void resumed_minimizer(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp)
{
    const int n = qp->n;
    int k;
    form_J(ws, n);
    if (ws->structured) {
        rows_times(ws, n, n, qp->g, ws->step);
        for (k = 0; k < n; ++k) { /* J (J'g), as matvec_transposed sums it */
            ws->z0[k] = NMPC_RT_QP_ZERO;
        }
        rows_axpy(ws, n, 0, n, ws->step, ws->z0);
    } else {
        NMPC_RT(matvec)(n, n, ws->Jt, NMPC_RT_QP_NMAX, qp->g, ws->step);
        NMPC_RT(matvec_transposed)(n, n, ws->Jt, NMPC_RT_QP_NMAX, ws->step, ws->z0);
    }
    for (k = 0; k < n; ++k) {
        ws->z0[k] = -ws->z0[k];
    }
}

/*
 * With a change of variables, H_w is factored in reversed order (qp.h): the lower
 * triangle of ws->Jt becomes that of P H_w P (P reverses the order of rows and columns),
 * in place: entry (k, c) takes (n-1-c, n-1-k), its mirror in the lower triangle.
 */
static void reverse_lower(NMPC_RT(qp_workspace) *ws, int n)
{
    int k, c;
    for (k = 0; k < n; ++k) {
        for (c = 0; c <= k; ++c) {
            const int k2 = n - 1 - c, c2 = n - 1 - k; /* (k2, c2) after (k, c): swap once */
            if (k2 > k || (k2 == k && c2 > c)) {
                nmpc_rt_real *x = ws->Jt + k * NMPC_RT_QP_NMAX + c;
                nmpc_rt_real *y = ws->Jt + k2 * NMPC_RT_QP_NMAX + c2;
                const nmpc_rt_real t = *x;
                *x = *y;
                *y = t;
            }
        }
    }
}

/*
 * With a change of variables z = T w (qp.h): Jt = U_w^-1 T' from the reversed factor
 * L = P U_w P (lower triangular, in ws->Jt), column by column, without U_w^-1: column i of
 * Jt is U_w^-1 (row i of T)' = P L^-1 P (row i of T)', by forward substitution with L from
 * row n-1-i on (P (row i of T)' is zero before it; nmpc_rt_dot from there), so that Jt is
 * upper triangular and row k starts at column k (ws->row_start). The columns are written
 * to the upper triangle while L's strict lower triangle is still read (its diagonal is
 * kept in ws->work first), which is then cleared.
 */
NMPC_RT_NOINLINE static void change_variables(NMPC_RT(qp_workspace) *ws,
                                              const NMPC_RT(qp_problem) *qp)
{
    const int n = qp->n, ldt = NMPC_RT_QP_STRIDE(qp->ldt, n);
    nmpc_rt_real *y = ws->step; /* the column, reversed: y[a] is entry n-1-a */
    int i, a;
    for (a = 0; a < n; ++a) {
        ws->work[a] = ws->Jt[a * (NMPC_RT_QP_NMAX + 1)];
    }
    for (i = 0; i < n; ++i) {
        const nmpc_rt_real *t = qp->T + i * ldt;
        const int first = n - 1 - i;
        for (a = first; a < n; ++a) {
            const nmpc_rt_real *row = ws->Jt + a * NMPC_RT_QP_NMAX;
            y[a] = (t[n - 1 - a] - nmpc_rt_dot(a - first, row + first, y + first)) / ws->work[a];
        }
        for (a = first; a < n; ++a) {
            ws->Jt[(n - 1 - a) * NMPC_RT_QP_NMAX + i] = y[a];
        }
    }
    for (i = 0; i < n; ++i) {
        for (a = 0; a < i; ++a) {
            ws->Jt[i * NMPC_RT_QP_NMAX + a] = NMPC_RT_QP_ZERO;
        }
        ws->row_start[i] = i;
    }
    ws->structured = 1;
    ws->inverted = 1;
}

/* out = scale x, reversed (out_c = scale x_{n-1-c}) with a change of variables. */
static void scaled_row(int n, const nmpc_rt_real *x, nmpc_rt_real scale, int reversed,
                       nmpc_rt_real *out)
{
    int c;
    for (c = 0; c < n && !reversed; ++c) {
        out[c] = scale * x[c];
    }
    for (c = 0; c < n && reversed; ++c) {
        out[c] = scale * x[n - 1 - c];
    }
}

/* Step 0: H = L_H L_H' (J = L_H^-T, formed when a constraint needs it; from H, from the
   Hessian already in ws->Jt, or from H and the rank-one updates of update), and the
   unconstrained minimizer z0 = -H^-1 g = -L_H^-T L_H^-1 g: the dual feasible starting point
   with no active constraint; then the rows' 1-norms and the warm start factored in. With a
   change of variables, H_w = U_w U_w' in reversed order (its rows and the updates' rows
   reversed), J' = U_w^-1 T' formed at once (change_variables) and z0 = -J J' g.
   Returns 0 if H (H_w) is not (numerically) positive definite. */
static int factor_hessian(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int start,
                          const hessian_update *update)
{
    const int n = qp->n;
    const int ldh = NMPC_RT_QP_STRIDE(qp->ldh, n);
    const int reversed = qp->T != 0;
    int c, k;
    for (k = 0; k < n && !reversed && (start == FROM_H || start == UPDATED); ++k) {
        const nmpc_rt_real *row = qp->H + k * ldh;
        for (c = 0; c <= k; ++c) {
            ws->Jt[k * NMPC_RT_QP_NMAX + c] = row[c];
        }
        for (c = k + 1; c < n; ++c) {
            ws->Jt[k * NMPC_RT_QP_NMAX + c] = NMPC_RT_QP_ZERO;
        }
    }
    for (k = 0; k < n && reversed && (start == FROM_H || start == UPDATED); ++k) {
        const nmpc_rt_real *column = qp->H_w + (n - 1 - k); /* (k, c) of P H_w P: H_w's */
        for (c = 0; c <= k; ++c) {                          /* (n-1-c, n-1-k), lower */
            ws->Jt[k * NMPC_RT_QP_NMAX + c] = column[(n - 1 - c) * ldh];
        }
        for (c = k + 1; c < n; ++c) {
            ws->Jt[k * NMPC_RT_QP_NMAX + c] = NMPC_RT_QP_ZERO;
        }
    }
    if (reversed && start == PREPARED) { /* the Hessian in w, prepared in ws->Jt */
        reverse_lower(ws, n);
    }
    if (NMPC_RT(cholesky)(n, ws->Jt, NMPC_RT_QP_NMAX, NMPC_RT_QP_PD_TOL) != 0) {
        return 0;
    }
    for (k = 0; start == UPDATED && k < update->p; k += 2) { /* two rows per pass */
        const int ldu = NMPC_RT_QP_STRIDE(update->ldu, n);
        const nmpc_rt_real *row = update->U + k * ldu;
        scaled_row(n, row, update->scale, reversed, ws->work);
        if (k + 1 == update->p) {
            NMPC_RT(cholesky_update)(n, ws->Jt, NMPC_RT_QP_NMAX, ws->work);
            break;
        }
        scaled_row(n, row + ldu, update->scale, reversed, ws->d); /* d: free until the warm
                                                                     start */
        NMPC_RT(cholesky_update_pair)(n, ws->Jt, NMPC_RT_QP_NMAX, ws->work, ws->d);
    }
    ws->inverted = 0;
    ws->structured = 0;
    if (qp->T != 0) {
        change_variables(ws, qp);
        resumed_minimizer(ws, qp);
    } else {
        for (k = 0; k < n; ++k) {
            ws->z0[k] = qp->g[k];
        }
        NMPC_RT(lower_solve)(n, ws->Jt, NMPC_RT_QP_NMAX, ws->z0);
        NMPC_RT(lower_transposed_solve)(n, ws->Jt, NMPC_RT_QP_NMAX, ws->z0);
        for (k = 0; k < n; ++k) {
            ws->z0[k] = -ws->z0[k];
        }
    }
    for (c = 0; c < qp->m; ++c) {
        ws->row_norm1[c] = abs_sum(row_length(qp, c), row_of(qp, c));
    }
    add_warm_start(ws, qp);
    return 1;
}

/* (a) The step directions for constraint p: d = J'n_p; the primal one z_step = J2 d2 (formed
   later, for a primal step), the dual one r = R^-1 d1. Returns whether n_p depends on the
   active normals (no primal step), with ||d|| and ||d2||^2. */
static int step_directions(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int p,
                           int side, nmpc_rt_real *dnorm, nmpc_rt_real *d2norm2)
{
    const int n = qp->n, q = ws->q;
    nmpc_rt_real dnorm2;
    int k;
    transformed_normal(ws, qp, p, side, ws->d);
    dnorm2 = nmpc_rt_dot(n, ws->d, ws->d);
    *dnorm = NMPC_RT_SQRT(dnorm2);
    *d2norm2 = nmpc_rt_dot(n - q, ws->d + q, ws->d + q);
    for (k = 0; k < q; ++k) {
        ws->r[k] = ws->d[k];
    }
    NMPC_RT(upper_solve)(q, ws->R, NMPC_RT_QP_NMAX, ws->r);
    return *d2norm2 <= NMPC_RT_QP_DEP_TOL * NMPC_RT_QP_DEP_TOL * dnorm2;
}

/* (b) The partial step length t1: the first active multiplier to reach zero along -r (only
   significantly positive r_j count). Returns its position l, or -1 (no dual step). */
static int partial_step(const NMPC_RT(qp_workspace) *ws, nmpc_rt_real dnorm, nmpc_rt_real *t1)
{
    int k, l = -1;
    *t1 = NMPC_RT_QP_ZERO;
    for (k = 0; k < ws->q; ++k) {
        if (ws->r[k] * ws->normal_norm[k] > NMPC_RT_QP_DEP_TOL * dnorm) {
            const nmpc_rt_real uk = ws->u[k] > NMPC_RT_QP_ZERO ? ws->u[k] : NMPC_RT_QP_ZERO;
            const nmpc_rt_real ratio = uk / ws->r[k];
            if (l < 0 || ratio < *t1) {
                *t1 = ratio;
                l = k;
            }
        }
    }
    return l;
}

/* Step 2: steps towards the violated constraint p (on side, by violation) until a full step
   adds it (CONSTRAINT_ADDED), each partial or dual step dropping the active constraint whose
   multiplier reaches zero. Returns MAX_ITERATIONS or INFEASIBLE when the solve ends here. */
static int add_violated(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int p,
                        int side, nmpc_rt_real violation, int max_iterations, int *iterations,
                        nmpc_rt_real *z)
{
    const int n = qp->n;
    nmpc_rt_real u_plus = NMPC_RT_QP_ZERO; /* multiplier of p while it is being added */
    for (;;) {
        const int q = ws->q;
        nmpc_rt_real dnorm, d2norm2, t, t1, t2;
        int k, l, dependent, full;
        if (*iterations >= max_iterations) {
            return NMPC_RT_QP_MAX_ITERATIONS;
        }
        dependent = step_directions(ws, qp, p, side, &dnorm, &d2norm2);
        l = partial_step(ws, dnorm, &t1);
        /* (c) no primal step (n_p depends on the active normals) and no dual step: the
           constraints are infeasible. */
        if (dependent && l < 0) {
            return NMPC_RT_QP_INFEASIBLE;
        }
        if (dependent) {
            /* (d) dual step only: z unchanged, drop constraint l. */
            t = t1;
            for (k = 0; k < q; ++k) {
                ws->u[k] -= t * ws->r[k];
            }
            u_plus += t;
            drop_constraint(ws, n, l);
            ++*iterations;
            continue;
        }
        /* (e) full step length t2 makes p active: n_p'z_step = ||d2||^2. */
        t2 = violation / d2norm2;
        null_space_step(ws, n, q);
        full = l < 0 || t2 <= t1;
        t = full ? t2 : t1;
        nmpc_rt_axpy(n, t, ws->step, z);
        for (k = 0; k < q; ++k) {
            ws->u[k] -= t * ws->r[k];
        }
        u_plus += t;
        ++*iterations;
        if (full) {
            /* full step: p joins the active set, back to step 1. */
            add_constraint(ws, n, p, side, dnorm, u_plus, 0, 0, 0);
            return CONSTRAINT_ADDED;
        }
        /* partial step: drop l, p stays violated by the rest. */
        violation -= t * d2norm2;
        drop_constraint(ws, n, l);
    }
}

/* The Goldfarb-Idnani iterations from a dual feasible z: step 1 chooses the most violated
   constraint (none: z is optimal, SOLVED), step 2 adds it. Returns the status. */
static int iterate(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp, int max_iterations,
                   int *iterations, nmpc_rt_real *z)
{
    for (;;) {
        int side = NMPC_RT_QP_LOWER, status;
        nmpc_rt_real violation;
        const int p = NMPC_RT(qp_most_violated)(ws, qp, z, &side, &violation);
        if (p < 0) {
            return NMPC_RT_QP_SOLVED;
        }
        status = add_violated(ws, qp, p, side, violation, max_iterations, iterations, z);
        if (status != CONSTRAINT_ADDED) {
            return status;
        }
    }
}

static int solve(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                 const NMPC_RT(qp_working_set) *warm_start_set, int max_iterations,
                 NMPC_RT(qp_result) *result, int start, const hessian_update *update)
{
    int status, iterations = 0;
    if (!valid_input(ws, qp, warm_start_set, max_iterations, result)) {
        return reject_input(ws, qp, result);
    }
    if (start != RESUMED) {
        reset_working_set(ws, qp, warm_start_set);
    }
    if (bounds_crossed(qp)) {
        return fail(ws, qp, NMPC_RT_QP_INFEASIBLE, result);
    }
    if (start == RESUMED) {
        resumed_minimizer(ws, qp);
    } else if (!factor_hessian(ws, qp, start, update)) {
        return fail(ws, qp, NMPC_RT_QP_NOT_POSITIVE_DEFINITE, result);
    }
    if (dual_feasible_start(ws, qp, max_iterations, &iterations, result->z) != 0) {
        status = NMPC_RT_QP_MAX_ITERATIONS;
    } else {
        status = iterate(ws, qp, max_iterations, &iterations, result->z);
    }
    write_result(ws, qp, status, iterations, result);
    return status;
}

int NMPC_RT(qp_solve)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                      const NMPC_RT(qp_working_set) *warm_start, int max_iterations,
                      NMPC_RT(qp_result) *result)
{
    return solve(ws, qp, warm_start, max_iterations, result, FROM_H, 0);
}

int NMPC_RT(qp_solve_prepared)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                               const NMPC_RT(qp_working_set) *warm_start, int max_iterations,
                               NMPC_RT(qp_result) *result)
{
    return solve(ws, qp, warm_start, max_iterations, result, PREPARED, 0);
}

int NMPC_RT(qp_solve_updated)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                              const nmpc_rt_real *U, int p, int ldu, nmpc_rt_real scale,
                              const NMPC_RT(qp_working_set) *warm_start, int max_iterations,
                              NMPC_RT(qp_result) *result)
{
    hessian_update update;
    update.p = p;
    update.U = U;
    update.ldu = ldu;
    update.scale = scale;
    return solve(ws, qp, warm_start, max_iterations, result, UPDATED, &update);
}

int NMPC_RT(qp_resume)(NMPC_RT(qp_workspace) *ws, const NMPC_RT(qp_problem) *qp,
                       int max_iterations, NMPC_RT(qp_result) *result)
{
    return solve(ws, qp, 0, max_iterations, result, RESUMED, 0);
}

const char *NMPC_RT(qp_status_message)(int status)
{
    switch (status) {
    case NMPC_RT_QP_SOLVED:
        return "solved";
    case NMPC_RT_QP_MAX_ITERATIONS:
        return "iteration limit reached";
    case NMPC_RT_QP_INFEASIBLE:
        return "infeasible constraints";
    case NMPC_RT_QP_NOT_POSITIVE_DEFINITE:
        return "Hessian not positive definite";
    case NMPC_RT_QCQP_INEXACT:
        return "multiplier search stopped at the best feasible iterate";
    case NMPC_RT_QCQP_PENALIZED:
        return "quadratic constraint violated at the penalty multiplier (exact-penalty solution)";
    case NMPC_RT_QP_INVALID_INPUT:
        return "invalid input";
    default:
        return "unknown status";
    }
}
