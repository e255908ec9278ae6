/*
 * Unit tests of the C runtime's QP and QCQP solvers, built once per precision (the test
 * nmpc_rt_config.h in config_double/ or config_float/ decides). Checks KKT residuals of
 * random strictly convex QPs, degenerate and infeasible QPs, the warm start, and the QCQP
 * with an active, an inactive and an unreachable ellipsoid. Prints one line per failure and
 * a summary; exits 1 on any failure.
 */
#include <stdio.h>
#include <string.h>

#include "linalg.h"
#include "check.h"
#include "qcqp.h"

#define N 15
#define M 20
#define P 6
#define INF_REAL ((nmpc_rt_real)INFINITY)

/* Residual tolerance: the problems below have cond(H) <= ~20 and entries O(1); a backward
   stable solve leaves KKT residuals of a few n eps relative. 100 n eps leaves room for the
   active-set updates (double: 3e-13, float: 2e-4) and still catches a wrong step. */
#define KKT_TOL (NMPC_RT_LITERAL(100.0) * (nmpc_rt_real)N * NMPC_RT_MACHINE_EPS)


/* xorshift64*: deterministic uniform numbers in [-1, 1). */
static unsigned long long rng_state = 0x9E3779B97F4A7C15ULL;
static nmpc_rt_real uniform(void)
{
    unsigned long long x = rng_state;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    rng_state = x;
    return (nmpc_rt_real)((double)((x * 0x2545F4914F6CDD1DULL) >> 11) / 4503599627370496.0 -
                          1.0);
}

typedef struct {
    int n, m;
    nmpc_rt_real H[N * N], g[N], A[(M + 8) * N], lbA[M + 8], ubA[M + 8], lb[N], ub[N];
} problem_data;

static NMPC_RT(qp_problem) view(const problem_data *d)
{
    NMPC_RT(qp_problem) qp;
    qp.n = d->n;
    qp.m = d->m;
    qp.H = d->H;
    qp.g = d->g;
    qp.A = d->A;
    qp.lbA = d->lbA;
    qp.ubA = d->ubA;
    qp.lb = d->lb;
    qp.ub = d->ub;
    qp.ldh = 0; /* contiguous */
    qp.lda = 0;
    qp.row_end = 0; /* full rows */
    qp.T = 0;       /* no change of variables */
    qp.H_w = 0;
    qp.ldt = 0;
    return qp;
}

/* H = B'B / n + I/2 (cond <= ~20), g large enough to leave the feasible set, rows with
   bounds around A z_c for a z_c inside the box (feasible); row i zero from column
   row_end[i] on (row_end NULL: full rows). */
static void random_problem_with_extents(problem_data *d, int n, int m, const int *row_end)
{
    nmpc_rt_real B[N * N], zc[N];
    int i, j, k;
    d->n = n;
    d->m = m;
    for (i = 0; i < n * n; ++i) {
        B[i] = uniform();
    }
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            nmpc_rt_real s = 0;
            for (k = 0; k < n; ++k) {
                s += B[k * n + i] * B[k * n + j];
            }
            d->H[i * n + j] = s / (nmpc_rt_real)n + (i == j ? NMPC_RT_LITERAL(0.5) : 0);
        }
        d->g[i] = 3 * uniform();
        zc[i] = NMPC_RT_LITERAL(0.5) * uniform();
        d->lb[i] = -1;
        d->ub[i] = 1;
    }
    for (i = 0; i < m; ++i) {
        nmpc_rt_real center = 0;
        for (j = 0; j < n; ++j) {
            d->A[i * n + j] = uniform();
            if (row_end != 0 && j >= row_end[i]) {
                d->A[i * n + j] = 0;
            }
            center += d->A[i * n + j] * zc[j];
        }
        d->lbA[i] = center - NMPC_RT_LITERAL(0.3) - NMPC_RT_LITERAL(0.25) * uniform();
        d->ubA[i] = center + NMPC_RT_LITERAL(0.3) + NMPC_RT_LITERAL(0.25) * uniform();
    }
}

static void random_problem(problem_data *d, int n, int m)
{
    random_problem_with_extents(d, n, m, 0);
}

static nmpc_rt_real absolute(nmpc_rt_real x)
{
    return x < 0 ? -x : x;
}

/*
 * KKT residuals (relative, as in tests/helpers/qp_problems.py): stationarity of
 * H z + g + extra = A'y_rows + y_bounds, primal violation, and complementarity (a nonzero
 * multiplier on a side that is not active).
 */
static void check_kkt(const char *test, const problem_data *d, const NMPC_RT(qp_result) *r,
                      const nmpc_rt_real *extra)
{
    const int n = d->n, m = d->m;
    nmpc_rt_real worst_stat = 0, worst_primal = 0, worst_compl = 0, y_max = 1, scale = 1;
    int i, j;
    for (i = 0; i < n; ++i) {
        scale += absolute(d->g[i]);
        for (j = 0; j < n; ++j) {
            scale += absolute(d->H[i * n + j]) * absolute(r->z[j]);
        }
        if (absolute(r->y_bounds[i]) + 1 > y_max) {
            y_max = absolute(r->y_bounds[i]) + 1;
        }
    }
    for (i = 0; i < m; ++i) {
        if (absolute(r->y_rows[i]) + 1 > y_max) {
            y_max = absolute(r->y_rows[i]) + 1;
        }
    }
    for (i = 0; i < n; ++i) {
        nmpc_rt_real s = d->g[i] - r->y_bounds[i] + (extra != 0 ? extra[i] : 0);
        for (j = 0; j < n; ++j) {
            s += d->H[i * n + j] * r->z[j];
        }
        for (j = 0; j < m; ++j) {
            s -= d->A[j * n + i] * r->y_rows[j];
        }
        if (absolute(s) / scale > worst_stat) {
            worst_stat = absolute(s) / scale;
        }
    }
    for (i = 0; i < m + n; ++i) {
        nmpc_rt_real value = 0, lo, hi, y, v;
        if (i < m) {
            for (j = 0; j < n; ++j) {
                value += d->A[i * n + j] * r->z[j];
            }
            lo = d->lbA[i];
            hi = d->ubA[i];
            y = r->y_rows[i];
        } else {
            value = r->z[i - m];
            lo = d->lb[i - m];
            hi = d->ub[i - m];
            y = r->y_bounds[i - m];
        }
        if (absolute(lo) < NMPC_RT_QP_INF && (v = (lo - value) / (1 + absolute(lo))) > worst_primal) {
            worst_primal = v;
        }
        if (absolute(hi) < NMPC_RT_QP_INF && (v = (value - hi) / (1 + absolute(hi))) > worst_primal) {
            worst_primal = v;
        }
        if (y > 0) {
            v = absolute(lo) < NMPC_RT_QP_INF ? y * absolute(value - lo) / (1 + absolute(lo)) : y;
        } else if (y < 0) {
            v = absolute(hi) < NMPC_RT_QP_INF ? -y * absolute(hi - value) / (1 + absolute(hi)) : -y;
        } else {
            v = 0;
        }
        if (v / y_max > worst_compl) {
            worst_compl = v / y_max;
        }
    }
    check(worst_stat <= KKT_TOL, test, "stationarity", (double)worst_stat);
    check(worst_primal <= KKT_TOL, test, "primal feasibility", (double)worst_primal);
    check(worst_compl <= KKT_TOL, test, "complementarity", (double)worst_compl);
    for (i = 0; i < r->active.size; ++i) {
        const int c = r->active.constraint[i];
        const nmpc_rt_real y = c < m ? r->y_rows[c] : r->y_bounds[c - m];
        check(y * (nmpc_rt_real)r->active.side[i] <= 0, test, "multiplier sign", (double)y);
    }
}

static NMPC_RT(qcqp_workspace) ws; /* the QP workspace is its first member */
static NMPC_RT(qp_result) result, second;
static NMPC_RT(qcqp_result) qcqp_result;

static void test_random_qps(void)
{
    problem_data d;
    int k, active_total = 0;
    for (k = 0; k < 50; ++k) {
        NMPC_RT(qp_problem) qp;
        random_problem(&d, N, M);
        qp = view(&d);
        check(NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 200, &result) == NMPC_RT_QP_SOLVED,
              "random", "status", (double)result.status);
        check_kkt("random", &d, &result, 0);
        active_total += result.active.size;
        /* warm start from the solution's own active set: same z, no iteration */
        check(NMPC_RT(qp_solve)(&ws.qp, &qp, &result.active, 200, &second) ==
                  NMPC_RT_QP_SOLVED && second.iterations == 0,
              "warm start", "status/iterations", (double)second.iterations);
        {
            nmpc_rt_real diff = 0;
            int i;
            for (i = 0; i < N; ++i) {
                if (absolute(second.z[i] - result.z[i]) > diff) {
                    diff = absolute(second.z[i] - result.z[i]);
                }
            }
            check(diff <= KKT_TOL, "warm start", "same solution", (double)diff);
        }
        /* a limit of one iteration less stops with MAX_ITERATIONS */
        if (result.iterations > 0) {
            check(NMPC_RT(qp_solve)(&ws.qp, &qp, 0, result.iterations - 1, &second) ==
                      NMPC_RT_QP_MAX_ITERATIONS,
                  "iteration limit", "status", (double)second.status);
        }
    }
    check(active_total >= 100, "random", "active constraints were exercised", active_total);
}

static void test_degenerate(void)
{
    problem_data d, base;
    NMPC_RT(qp_problem) qp;
    nmpc_rt_real z_f[N];
    int i, j;
    random_problem(&base, N, M);
    qp = view(&base);
    NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 200, &result);
    /* duplicate rows (8 copies of active or inactive rows) */
    d = base;
    d.m = M + 8;
    for (i = 0; i < 8; ++i) {
        memcpy(d.A + (M + i) * N, base.A + i * N, sizeof(nmpc_rt_real) * N);
        d.lbA[M + i] = base.lbA[i];
        d.ubA[M + i] = base.ubA[i];
    }
    qp = view(&d);
    check(NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 200, &second) == NMPC_RT_QP_SOLVED, "duplicates",
          "status", (double)second.status);
    check_kkt("duplicates", &d, &second, 0);
    /* zero-width rows and a fixed variable at a feasible point z_f */
    d = base;
    for (i = 0; i < N; ++i) {
        z_f[i] = NMPC_RT_LITERAL(0.5) * result.z[i];
    }
    z_f[0] = NMPC_RT_LITERAL(0.25);
    for (i = 0; i < M; ++i) {
        nmpc_rt_real v = 0;
        for (j = 0; j < N; ++j) {
            v += d.A[i * N + j] * z_f[j];
        }
        if (i < 4) {
            d.lbA[i] = d.ubA[i] = v;
        } else {
            d.lbA[i] = v < d.lbA[i] ? v : d.lbA[i];
            d.ubA[i] = v > d.ubA[i] ? v : d.ubA[i];
        }
    }
    d.lb[0] = d.ub[0] = NMPC_RT_LITERAL(0.25);
    qp = view(&d);
    check(NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 200, &second) == NMPC_RT_QP_SOLVED, "zero width",
          "status", (double)second.status);
    check_kkt("zero width", &d, &second, 0);
    /* a vertex where four constraints meet: min ||z - (3, 2)||^2, z <= 1, z0 + z1 <= 2,
       z0 - z1 <= 0; solution (1, 1) */
    memset(&d, 0, sizeof d);
    d.n = 2;
    d.m = 2;
    d.H[0] = d.H[3] = 2;
    d.g[0] = -6;
    d.g[1] = -4;
    d.A[0] = d.A[1] = d.A[2] = 1;
    d.A[3] = -1;
    d.lbA[0] = d.lbA[1] = -INF_REAL;
    d.ubA[0] = 2;
    d.ubA[1] = 0;
    d.lb[0] = d.lb[1] = -INF_REAL;
    d.ub[0] = d.ub[1] = 1;
    qp = view(&d);
    check(NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 200, &second) == NMPC_RT_QP_SOLVED, "vertex",
          "status", (double)second.status);
    check(absolute(second.z[0] - 1) <= KKT_TOL && absolute(second.z[1] - 1) <= KKT_TOL, "vertex",
          "solution (1, 1)", (double)second.z[0]);
    check(second.active.size == 2, "vertex", "a basis of two", second.active.size);
    check_kkt("vertex", &d, &second, 0);
}

static void test_infeasible(void)
{
    problem_data d, base;
    NMPC_RT(qp_problem) qp;
    int i, status;
    random_problem(&base, N, M);
    /* a'z >= 1 and -a'z >= 1 */
    d = base;
    d.m = M + 2;
    for (i = 0; i < N; ++i) {
        d.A[M * N + i] = base.A[i];
        d.A[(M + 1) * N + i] = -base.A[i];
    }
    d.lbA[M] = d.lbA[M + 1] = 1;
    d.ubA[M] = d.ubA[M + 1] = INF_REAL;
    qp = view(&d);
    status = NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 500, &result);
    check(status == NMPC_RT_QP_INFEASIBLE && result.iterations < 100, "contradicting rows",
          "status", (double)status);
    /* sum z >= n + 1 with |z| <= 1 */
    d = base;
    d.m = M + 1;
    for (i = 0; i < N; ++i) {
        d.A[M * N + i] = 1;
    }
    d.lbA[M] = (nmpc_rt_real)(N + 1);
    d.ubA[M] = INF_REAL;
    qp = view(&d);
    status = NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 500, &result);
    check(status == NMPC_RT_QP_INFEASIBLE && result.iterations < 100, "rows against box",
          "status", (double)status);
    /* crossed bounds of a row */
    d = base;
    d.lbA[3] = d.ubA[3] + 1;
    qp = view(&d);
    check(NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 500, &result) == NMPC_RT_QP_INFEASIBLE,
          "crossed row", "status", (double)result.status);
    /* not positive definite */
    d = base;
    d.H[5 * N + 5] = -1;
    qp = view(&d);
    check(NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 500, &result) == NMPC_RT_QP_NOT_POSITIVE_DEFINITE,
          "not positive definite", "status", (double)result.status);
}

/* The ellipsoid ||Lq z + cq||^2 <= r2 of P contiguous rows. */
static NMPC_RT(qcqp_ellipsoid) ellipsoid(const nmpc_rt_real *Lq, const nmpc_rt_real *cq,
                                         nmpc_rt_real r2)
{
    NMPC_RT(qcqp_ellipsoid) e;
    e.p = P;
    e.Lq = Lq;
    e.cq = cq;
    e.r2 = r2;
    e.ldl = 0;
    e.Lq_w = 0;
    return e;
}

/* The limits of a search without a work budget. */
static NMPC_RT(qcqp_limits) search_limits(nmpc_rt_real lam_max, int max_iterations,
                                          int max_multiplier_steps, nmpc_rt_real tolerance)
{
    NMPC_RT(qcqp_limits) limits;
    limits.lam_max = lam_max;
    limits.max_iterations = max_iterations;
    limits.max_multiplier_steps = max_multiplier_steps;
    limits.max_work = NMPC_RT_QCQP_UNLIMITED_WORK;
    limits.tolerance = tolerance;
    return limits;
}

/* An ellipsoid ||Lq z + cq||^2 <= r2 centered at a point z_c of the box (rows relaxed to
   contain it); r2 is `factor` times the value at the QP solution. */
static void make_ellipsoid(problem_data *d, nmpc_rt_real *Lq, nmpc_rt_real *cq,
                           nmpc_rt_real *r2, nmpc_rt_real factor, nmpc_rt_real offset)
{
    NMPC_RT(qp_problem) qp;
    nmpc_rt_real zc[N], value = 0;
    int i, j;
    qp = view(d);
    NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 200, &result);
    for (i = 0; i < N; ++i) {
        zc[i] = NMPC_RT_LITERAL(0.3) * uniform() + offset;
    }
    for (i = 0; i < P; ++i) {
        nmpc_rt_real s = 0, t = 0;
        for (j = 0; j < N; ++j) {
            Lq[i * N + j] = uniform();
            s += Lq[i * N + j] * zc[j];
            t += Lq[i * N + j] * result.z[j];
        }
        cq[i] = -s;
        value += (t - s) * (t - s);
    }
    for (i = 0; i < M; ++i) { /* rows contain z_c: the QCQP is feasible for offset 0 */
        nmpc_rt_real v = 0;
        for (j = 0; j < N; ++j) {
            v += d->A[i * N + j] * zc[j];
        }
        d->lbA[i] = v < d->lbA[i] ? v : d->lbA[i];
        d->ubA[i] = v > d->ubA[i] ? v : d->ubA[i];
    }
    *r2 = factor * value;
}

static void test_qcqp(void)
{
    const nmpc_rt_real tolerance = NMPC_RT_SINGLE_PRECISION ? NMPC_RT_LITERAL(1e-3)
                                                            : NMPC_RT_LITERAL(1e-8);
    nmpc_rt_real Lq[P * N], cq[P], r2, extra[N], residual[P];
    problem_data d;
    int k, i, j, status, active = 0;
    for (k = 0; k < 30; ++k) {
        NMPC_RT(qp_problem) qp;
        NMPC_RT(qcqp_ellipsoid) e;
        nmpc_rt_real h = 0;
        random_problem(&d, N, M);
        make_ellipsoid(&d, Lq, cq, &r2, k % 2 == 0 ? NMPC_RT_LITERAL(0.3) : NMPC_RT_LITERAL(3.0),
                       0);
        qp = view(&d);
        e = ellipsoid(Lq, cq, r2);
        const NMPC_RT(qcqp_limits) limits = search_limits(NMPC_RT_QP_INF, 500, 30, tolerance);
        status = NMPC_RT(qcqp_solve)(&ws, &qp, &e, 0, 0, &limits, 0, &qcqp_result);
        check(status == NMPC_RT_QP_SOLVED, "qcqp", "status", (double)status);
        for (i = 0; i < P; ++i) {
            residual[i] = cq[i];
            for (j = 0; j < N; ++j) {
                residual[i] += Lq[i * N + j] * qcqp_result.qp.z[j];
            }
            h += residual[i] * residual[i];
        }
        h -= r2;
        for (j = 0; j < N; ++j) {
            extra[j] = 0;
            for (i = 0; i < P; ++i) {
                extra[j] += 2 * qcqp_result.lam * Lq[i * N + j] * residual[i];
            }
        }
        /* KKT with the ellipsoid's gradient; h in the band when active, <= 0 when not
           (h carries rounding of ~P eps times the squares, below KKT_TOL r2) */
        check_kkt("qcqp", &d, &qcqp_result.qp, extra);
        check(h <= KKT_TOL * r2, "qcqp", "ellipsoid feasible", (double)h);
        if (qcqp_result.lam > 0) {
            ++active;
            check(h >= -(tolerance + KKT_TOL) * r2, "qcqp", "ellipsoid active", (double)h);
        }
        if (k % 2 == 1) {
            check(qcqp_result.lam == 0, "qcqp", "inactive ellipsoid: lam = 0",
                  (double)qcqp_result.lam);
        }
    }
    check(active >= 10, "qcqp", "active ellipsoids were exercised", active);
    /* unreachable ellipsoid: its center far outside the box */
    {
        NMPC_RT(qp_problem) qp;
        NMPC_RT(qcqp_ellipsoid) e;
        random_problem(&d, N, M);
        make_ellipsoid(&d, Lq, cq, &r2, NMPC_RT_LITERAL(0.3), 10);
        qp = view(&d);
        e = ellipsoid(Lq, cq, 1);
        const NMPC_RT(qcqp_limits) limits = search_limits(NMPC_RT_QP_INF, 500, 50, tolerance);
        status = NMPC_RT(qcqp_solve)(&ws, &qp, &e, 0, 0, &limits, 0, &qcqp_result);
        check(status == NMPC_RT_QP_INFEASIBLE && qcqp_result.multiplier_steps < 30,
              "qcqp infeasible", "status", (double)status);
    }
}

/* The same bits: status, iterations, z, multipliers and active set. */
static int same_result(const NMPC_RT(qp_result) *a, const NMPC_RT(qp_result) *b, int n, int m)
{
    return a->status == b->status && a->iterations == b->iterations &&
           memcmp(a->z, b->z, sizeof(nmpc_rt_real) * (size_t)n) == 0 &&
           memcmp(a->y_rows, b->y_rows, sizeof(nmpc_rt_real) * (size_t)m) == 0 &&
           memcmp(a->y_bounds, b->y_bounds, sizeof(nmpc_rt_real) * (size_t)n) == 0 &&
           a->active.size == b->active.size &&
           memcmp(a->active.constraint, b->active.constraint,
                  sizeof(int) * (size_t)a->active.size) == 0 &&
           memcmp(a->active.side, b->active.side, sizeof(int) * (size_t)a->active.size) == 0;
}

/*
 * Row extents (qp.h row_end): random rows zero from a random column on, solved with full
 * rows and with their extents, whose entries beyond are NaN there (never read): the QP
 * (cold and warm started) and the QCQP give bit-identical results.
 */
static void test_row_extents(void)
{
    static problem_data d, poisoned;
    nmpc_rt_real Lq[P * N], cq[P], r2;
    int row_end[M];
    int k, i, j, active_rows = 0, active_ellipsoids = 0;
    for (k = 0; k < 40; ++k) {
        NMPC_RT(qp_problem) full, cut;
        NMPC_RT(qcqp_ellipsoid) e;
        for (i = 0; i < M; ++i) { /* 0 .. N, each about as often */
            row_end[i] = (int)((uniform() + 1) * (nmpc_rt_real)(N + 1) / 2);
            row_end[i] = row_end[i] > N ? N : row_end[i];
        }
        random_problem_with_extents(&d, N, M, row_end);
        if (k % 2 == 1) {
            make_ellipsoid(&d, Lq, cq, &r2, NMPC_RT_LITERAL(0.3), 0);
        }
        poisoned = d;
        for (i = 0; i < M; ++i) {
            for (j = row_end[i]; j < N; ++j) {
                poisoned.A[i * N + j] = (nmpc_rt_real)NAN;
            }
        }
        full = view(&d);
        cut = view(&poisoned);
        cut.row_end = row_end;
        if (k % 2 == 0) {
            NMPC_RT(qp_solve)(&ws.qp, &full, 0, 200, &result);
            NMPC_RT(qp_solve)(&ws.qp, &cut, 0, 200, &second);
            check(result.status == NMPC_RT_QP_SOLVED && same_result(&result, &second, N, M),
                  "row extents", "QP bit-identical", k);
            for (i = 0; i < result.active.size; ++i) {
                active_rows += result.active.constraint[i] < M;
            }
            /* warm started from the active set minus its last constraint */
            result.active.size = result.active.size > 0 ? result.active.size - 1 : 0;
            second.active = result.active;
            NMPC_RT(qp_solve)(&ws.qp, &full, &result.active, 200, &result);
            NMPC_RT(qp_solve)(&ws.qp, &cut, &second.active, 200, &second);
            check(same_result(&result, &second, N, M), "row extents",
                  "warm-started QP bit-identical", k);
        } else {
            NMPC_RT(qcqp_result) cut_result;
            e = ellipsoid(Lq, cq, r2);
            const NMPC_RT(qcqp_limits) limits = search_limits(
                NMPC_RT_QP_INF, 500, 30,
                NMPC_RT_SINGLE_PRECISION ? NMPC_RT_LITERAL(1e-3) : NMPC_RT_LITERAL(1e-8));
            NMPC_RT(qcqp_solve)(&ws, &full, &e, 0, 0, &limits, 0, &qcqp_result);
            NMPC_RT(qcqp_solve)(&ws, &cut, &e, 0, 0, &limits, 0, &cut_result);
            active_ellipsoids += qcqp_result.lam > 0;
            check(qcqp_result.status == NMPC_RT_QP_SOLVED &&
                      qcqp_result.status == cut_result.status &&
                      qcqp_result.multiplier_steps == cut_result.multiplier_steps &&
                      memcmp(&qcqp_result.lam, &cut_result.lam, sizeof(nmpc_rt_real)) == 0 &&
                      memcmp(&qcqp_result.h, &cut_result.h, sizeof(nmpc_rt_real)) == 0 &&
                      same_result(&qcqp_result.qp, &cut_result.qp, N, M),
                  "row extents", "QCQP bit-identical", k);
        }
    }
    check(active_rows >= 40, "row extents", "active rows were exercised", active_rows);
    check(active_ellipsoids >= 10, "row extents", "active ellipsoids were exercised",
          active_ellipsoids);
    /* an extent beyond n is invalid input */
    row_end[0] = N + 1;
    {
        NMPC_RT(qp_problem) cut = view(&d);
        cut.row_end = row_end;
        check(NMPC_RT(qp_solve)(&ws.qp, &cut, 0, 200, &second) == NMPC_RT_QP_INVALID_INPUT,
              "row extents", "row_end > n refused", second.status);
    }
}

/* The norm of a Givens rotation where the squares of its entries underflow or overflow
   (float: below 1.1e-19, above 1.8e19), and where they do not. */
static void test_givens_norm(void)
{
    const nmpc_rt_real tiny = NMPC_RT_SQRT(NMPC_RT_SMALLEST_NORMAL) * NMPC_RT_LITERAL(1e-10);
    const nmpc_rt_real huge = NMPC_RT_SQRT(NMPC_RT_LARGEST);
    const nmpc_rt_real eps = NMPC_RT_MACHINE_EPS;
    const nmpc_rt_real alone = nmpc_rt_givens_norm(NMPC_RT_LITERAL(0.0), tiny);
    const nmpc_rt_real small = nmpc_rt_givens_norm(3 * tiny, -4 * tiny);
    const nmpc_rt_real large = nmpc_rt_givens_norm(-3 * huge, 4 * huge);
    check(nmpc_rt_givens_norm(NMPC_RT_LITERAL(3.0), NMPC_RT_LITERAL(4.0)) ==
              NMPC_RT_LITERAL(5.0), "givens norm", "plain (3, 4)", 0);
    check(tiny * tiny == NMPC_RT_LITERAL(0.0), "givens norm", "the square underflows", 0);
    check(alone == tiny, "givens norm", "(0, b) with b^2 underflowing is |b|",
          (double)(alone / tiny));
    check(NMPC_RT_FABS(small / (5 * tiny) - 1) <= 2 * eps, "givens norm",
          "(3t, -4t) with underflowing squares is 5t", (double)(small / (5 * tiny) - 1));
    check(NMPC_RT_FABS(large / (5 * huge) - 1) <= 2 * eps, "givens norm",
          "(-3T, 4T) with overflowing squares is 5T", (double)(large / (5 * huge) - 1));
}

/* A QCQP whose QP solution is not finite (here a NaN in g, as a rounding breakdown leaves
   it) is no solution: NOT_POSITIVE_DEFINITE, never SOLVED, INEXACT or PENALIZED. */
static void test_non_finite_result(void)
{
    static problem_data d;
    NMPC_RT(qp_problem) qp;
    NMPC_RT(qcqp_ellipsoid) e;
    nmpc_rt_real Lq[P * N], cq[P], r2;
    NMPC_RT(qcqp_limits) limits;
    int status;
    random_problem(&d, N, 0);
    make_ellipsoid(&d, Lq, cq, &r2, NMPC_RT_LITERAL(0.3), 0);
    d.g[0] = (nmpc_rt_real)NAN;
    qp = view(&d);
    e = ellipsoid(Lq, cq, r2);
    limits = search_limits(NMPC_RT_LITERAL(0.1), 100, 3, NMPC_RT_LITERAL(1e-3));
    status = NMPC_RT(qcqp_solve)(&ws, &qp, &e, 0, NMPC_RT_LITERAL(0.1), &limits, 0,
                                 &qcqp_result);
    check(status == NMPC_RT_QP_NOT_POSITIVE_DEFINITE && qcqp_result.status == status,
          "non-finite result", "a NaN solution of a soft QCQP is no solution", status);
}

int main(void)
{
    test_givens_norm();
    test_non_finite_result();
    test_random_qps();
    test_degenerate();
    test_infeasible();
    test_qcqp();
    test_row_extents();
    printf("%s precision: %d checks, %d failed\n",
           NMPC_RT_SINGLE_PRECISION ? "single" : "double", checks, failures);
    return failures == 0 ? 0 : 1;
}
