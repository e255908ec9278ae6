/*
 * linalg.h: small dense kernels for the QP solver. Matrices are row-major with a leading
 * dimension (row stride) argument. The tiny vector kernels are static inline (no symbol);
 * the others are external, prefixed through NMPC_RT().
 */
#ifndef NMPC_RT_LINALG_H
#define NMPC_RT_LINALG_H

#include "nmpc_rt.h"

/*
 * x'y with two partial sums, of the even and of the odd indices (each in index order),
 * added at the end: half the dependent additions of one running sum (faster where the
 * addition latency limits, as on x86), and few instructions per product (as on Cortex-M).
 */
static inline nmpc_rt_real nmpc_rt_dot(int n, const nmpc_rt_real *x, const nmpc_rt_real *y)
{
    nmpc_rt_real even = NMPC_RT_LITERAL(0.0), odd = NMPC_RT_LITERAL(0.0);
    int i;
    for (i = 0; i + 1 < n; i += 2) {
        even += x[i] * y[i];
        odd += x[i + 1] * y[i + 1];
    }
    if (i < n) {
        even += x[i] * y[i];
    }
    return even + odd;
}

/*
 * The two dot products x0'y and x1'y, each summed exactly as nmpc_rt_dot sums it (the same
 * results), in one pass that loads y once for both.
 */
static inline void nmpc_rt_dot2(int n, const nmpc_rt_real *x0, const nmpc_rt_real *x1,
                                const nmpc_rt_real *y, nmpc_rt_real *d0, nmpc_rt_real *d1)
{
    nmpc_rt_real even0 = NMPC_RT_LITERAL(0.0), odd0 = NMPC_RT_LITERAL(0.0);
    nmpc_rt_real even1 = NMPC_RT_LITERAL(0.0), odd1 = NMPC_RT_LITERAL(0.0);
    int i;
    for (i = 0; i + 1 < n; i += 2) {
        const nmpc_rt_real y0 = y[i];
        const nmpc_rt_real y1 = y[i + 1];
        even0 += x0[i] * y0;
        odd0 += x0[i + 1] * y1;
        even1 += x1[i] * y0;
        odd1 += x1[i + 1] * y1;
    }
    if (i < n) {
        even0 += x0[i] * y[i];
        even1 += x1[i] * y[i];
    }
    *d0 = even0 + odd0;
    *d1 = even1 + odd1;
}

/* y += a x */
static inline void nmpc_rt_axpy(int n, nmpc_rt_real a, const nmpc_rt_real *x, nmpc_rt_real *y)
{
    int i;
    for (i = 0; i < n; ++i) {
        y[i] += a * x[i];
    }
}

/*
 * h = sqrt(a^2 + b^2) of the Givens rotation of (a, b), b != 0. The squares underflow where
 * |a|, |b| are below sqrt(smallest normal) (1.1e-19 in float: the transformed normal of a
 * nearly dependent constraint has such entries; h = 0 then made the rotation 0 / 0) and
 * overflow above sqrt(largest) (1.8e19): there, h = m sqrt((a/m)^2 + (b/m)^2) with
 * m = max(|a|, |b|). Elsewhere the plain formula, so that ordinary rotations round as they
 * always did.
 */
static inline nmpc_rt_real nmpc_rt_givens_norm(nmpc_rt_real a, nmpc_rt_real b)
{
    const nmpc_rt_real h = NMPC_RT_SQRT(a * a + b * b);
    nmpc_rt_real m, am, bm;
    if (h >= NMPC_RT_SQRT(NMPC_RT_SMALLEST_NORMAL) && h <= NMPC_RT_LARGEST) {
        return h;
    }
    m = NMPC_RT_FABS(a) > NMPC_RT_FABS(b) ? NMPC_RT_FABS(a) : NMPC_RT_FABS(b);
    am = a / m;
    bm = b / m;
    return m * NMPC_RT_SQRT(am * am + bm * bm);
}

/*
 * Givens rotation that maps (a, b) to (h, 0), h = nmpc_rt_givens_norm(a, b): c = a / h,
 * s = b / h. Applied to two rows x, y: x <- c x + s y, y <- -s x + c y.
 */
static inline void nmpc_rt_rotate(int n, nmpc_rt_real c, nmpc_rt_real s, nmpc_rt_real *x,
                                  nmpc_rt_real *y)
{
    int i;
    for (i = 0; i < n; ++i) {
        const nmpc_rt_real xi = x[i];
        const nmpc_rt_real yi = y[i];
        x[i] = c * xi + s * yi;
        y[i] = c * yi - s * xi;
    }
}

/*
 * In-place Cholesky factorization A = L L' of the lower triangle of the n x n matrix A
 * (leading dimension lda), left-looking with nmpc_rt_dot; the strict upper triangle is not
 * touched. Returns 0, or j + 1 if the pivot of column j is not above tol times A_jj (not
 * numerically positive definite).
 */
int NMPC_RT(cholesky)(int n, nmpc_rt_real *A, int lda, nmpc_rt_real tol);

/* In-place inverse of a nonsingular lower triangular matrix, column by column by forward
   substitution with nmpc_rt_dot (its strict upper triangle is not touched); work holds n
   entries. */
void NMPC_RT(lower_inverse)(int n, nmpc_rt_real *L, int ldl, nmpc_rt_real *work);

/* L <- the lower Cholesky factor of L L' + x x' (a rank-one update by Givens rotations,
   column by column; x is overwritten). Never forms the sum: its rounding stays relative to
   each term (qcqp.c's Hessians at a large multiplier). */
void NMPC_RT(cholesky_update)(int n, nmpc_rt_real *L, int ldl, nmpc_rt_real *x);

/* cholesky_update by x, then by y (L L' + x x' + y y'), in one pass over L: the same
   numbers as the two calls. */
void NMPC_RT(cholesky_update_pair)(int n, nmpc_rt_real *L, int ldl, nmpc_rt_real *x,
                                   nmpc_rt_real *y);

/* y = A x, A m x n (leading dimension lda), y_i = nmpc_rt_dot(row i, x). */
void NMPC_RT(matvec)(int m, int n, const nmpc_rt_real *A, int lda, const nmpc_rt_real *x,
                     nmpc_rt_real *y);

/* y = A' x, A m x n (leading dimension lda), y of length n. */
void NMPC_RT(matvec_transposed)(int m, int n, const nmpc_rt_real *A, int lda,
                                const nmpc_rt_real *x, nmpc_rt_real *y);

/* In place x <- R^-1 x, R n x n upper triangular (leading dimension ldr). */
void NMPC_RT(upper_solve)(int n, const nmpc_rt_real *R, int ldr, nmpc_rt_real *x);

/* In place x <- R^-T x, R n x n upper triangular (leading dimension ldr). */
void NMPC_RT(upper_transposed_solve)(int n, const nmpc_rt_real *R, int ldr, nmpc_rt_real *x);

/* In place x <- L^-1 x, L n x n lower triangular (leading dimension ldl). */
void NMPC_RT(lower_solve)(int n, const nmpc_rt_real *L, int ldl, nmpc_rt_real *x);

/* In place x <- L^-T x, L n x n lower triangular (leading dimension ldl). */
void NMPC_RT(lower_transposed_solve)(int n, const nmpc_rt_real *L, int ldl, nmpc_rt_real *x);

#endif /* NMPC_RT_LINALG_H */
