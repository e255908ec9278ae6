/* linalg.c: see linalg.h. */
#include "linalg.h"

int NMPC_RT(cholesky)(int n, nmpc_rt_real *A, int lda, nmpc_rt_real tol, nmpc_rt_real *work)
{
    /* Right-looking: after column j is scaled, the trailing lower triangle is updated by
       A_ik -= L_ij L_kj (independent operations, so they pipeline), i.e. each entry has
       its products subtracted one at a time in the order of j. work[0, n): column j;
       work[n, 2n): the original diagonal (the reference of the pivot test). */
    nmpc_rt_real *column = work;
    nmpc_rt_real *diagonal = work + n;
    int i, j;
    for (j = 0; j < n; ++j) {
        diagonal[j] = A[j * lda + j];
    }
    for (j = 0; j < n; ++j) {
        const nmpc_rt_real pivot = A[j * lda + j];
        nmpc_rt_real diag;
        if (!(pivot > tol * diagonal[j])) { /* also catches NaN */
            return j + 1;
        }
        diag = NMPC_RT_SQRT(pivot);
        A[j * lda + j] = diag;
        for (i = j + 1; i < n; ++i) {
            A[i * lda + j] /= diag;
            column[i] = A[i * lda + j];
        }
        for (i = j + 1; i < n; ++i) {
            nmpc_rt_axpy(i - j, -column[i], column + j + 1, A + i * lda + j + 1);
        }
    }
    return 0;
}

void NMPC_RT(lower_inverse)(int n, nmpc_rt_real *L, int ldl, nmpc_rt_real *work)
{
    /* Row i of X = L^-1: X_ij = -(sum_{k=j}^{i-1} L_ik X_kj) / L_ii. The sums run over k
       ascending, accumulated row-wise in work (X_kj = 0 for j > k), then overwrite row i. */
    int i, j, k;
    for (i = 0; i < n; ++i) {
        nmpc_rt_real *rowi = L + i * ldl;
        const nmpc_rt_real inv_diag = NMPC_RT_LITERAL(1.0) / rowi[i];
        for (j = 0; j < i; ++j) {
            work[j] = NMPC_RT_LITERAL(0.0);
        }
        for (k = 0; k < i; ++k) {
            nmpc_rt_axpy(k + 1, rowi[k], L + k * ldl, work);
        }
        for (j = 0; j < i; ++j) {
            rowi[j] = -work[j] * inv_diag;
        }
        rowi[i] = inv_diag;
    }
}

void NMPC_RT(matvec)(int m, int n, const nmpc_rt_real *A, int lda, const nmpc_rt_real *x,
                     nmpc_rt_real *y)
{
    /* y_i = sum_j A_ij x_j in the order of j; the loop over i is innermost so that the m
       sums proceed side by side instead of as one chain of dependent additions. */
    int i, j;
    for (i = 0; i < m; ++i) {
        y[i] = NMPC_RT_LITERAL(0.0);
    }
    for (j = 0; j < n; ++j) {
        const nmpc_rt_real xj = x[j];
        for (i = 0; i < m; ++i) {
            y[i] += A[i * lda + j] * xj;
        }
    }
}

void NMPC_RT(matvec_transposed)(int m, int n, const nmpc_rt_real *A, int lda,
                                const nmpc_rt_real *x, nmpc_rt_real *y)
{
    int i, j;
    for (j = 0; j < n; ++j) {
        y[j] = NMPC_RT_LITERAL(0.0);
    }
    for (i = 0; i < m; ++i) {
        nmpc_rt_axpy(n, x[i], A + i * lda, y);
    }
}

void NMPC_RT(upper_solve)(int n, const nmpc_rt_real *R, int ldr, nmpc_rt_real *x)
{
    int i;
    for (i = n - 1; i >= 0; --i) {
        const nmpc_rt_real *rowi = R + i * ldr;
        x[i] = (x[i] - nmpc_rt_dot(n - 1 - i, rowi + i + 1, x + i + 1)) / rowi[i];
    }
}

void NMPC_RT(upper_transposed_solve)(int n, const nmpc_rt_real *R, int ldr, nmpc_rt_real *x)
{
    int i, k;
    for (i = 0; i < n; ++i) {
        nmpc_rt_real s = NMPC_RT_LITERAL(0.0);
        for (k = 0; k < i; ++k) {
            s += R[k * ldr + i] * x[k];
        }
        x[i] = (x[i] - s) / R[i * ldr + i];
    }
}

void NMPC_RT(lower_solve)(int n, const nmpc_rt_real *L, int ldl, nmpc_rt_real *x)
{
    int i;
    for (i = 0; i < n; ++i) {
        const nmpc_rt_real *rowi = L + i * ldl;
        x[i] = (x[i] - nmpc_rt_dot(i, rowi, x)) / rowi[i];
    }
}

void NMPC_RT(lower_transposed_solve)(int n, const nmpc_rt_real *L, int ldl, nmpc_rt_real *x)
{
    int i, k;
    for (i = n - 1; i >= 0; --i) {
        nmpc_rt_real s = NMPC_RT_LITERAL(0.0);
        for (k = i + 1; k < n; ++k) {
            s += L[k * ldl + i] * x[k];
        }
        x[i] = (x[i] - s) / L[i * ldl + i];
    }
}
