/*
 * linalg.h: small dense kernels for the QP solver. Matrices are row-major with a leading
 * dimension (row stride) argument. The tiny vector kernels are static inline (no symbol);
 * the others are external, prefixed through NMPC_RT().
 */
#ifndef NMPC_RT_LINALG_H
#define NMPC_RT_LINALG_H

#include "nmpc_rt.h"

/* x'y, summed in index order. */
static inline nmpc_rt_real nmpc_rt_dot(int n, const nmpc_rt_real *x, const nmpc_rt_real *y)
{
    nmpc_rt_real s = NMPC_RT_LITERAL(0.0);
    int i;
    for (i = 0; i < n; ++i) {
        s += x[i] * y[i];
    }
    return s;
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
 * Givens rotation that maps (a, b) to (h, 0), h = sqrt(a^2 + b^2): c = a / h, s = b / h.
 * Applied to two rows x, y: x <- c x + s y, y <- -s x + c y.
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
 * (leading dimension lda); the strict upper triangle is not touched. Returns 0, or j + 1 if
 * the pivot of column j is not above tol times A_jj (not numerically positive definite).
 * work holds 2 n entries.
 */
int NMPC_RT(cholesky)(int n, nmpc_rt_real *A, int lda, nmpc_rt_real tol, nmpc_rt_real *work);

/* In-place inverse of a nonsingular lower triangular matrix (its strict upper triangle is
   not touched); work holds n entries. */
void NMPC_RT(lower_inverse)(int n, nmpc_rt_real *L, int ldl, nmpc_rt_real *work);

/* y = A x, A m x n (leading dimension lda); each y_i summed in the order of j. */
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
