/* linalg.c: see linalg.h. */
#include "linalg.h"

int NMPC_RT(cholesky)(int n, nmpc_rt_real *A, int lda, nmpc_rt_real tol)
{
    int i, j;
    for (j = 0; j < n; ++j) {
        nmpc_rt_real *rowj = A + j * lda;
        const nmpc_rt_real pivot = rowj[j] - nmpc_rt_dot(j, rowj, rowj);
        nmpc_rt_real diag;
        if (!(pivot > tol * rowj[j])) { /* also catches NaN */
            return j + 1;
        }
        diag = NMPC_RT_SQRT(pivot);
        rowj[j] = diag;
        for (i = j + 1; i < n; ++i) {
            nmpc_rt_real *rowi = A + i * lda;
            rowi[j] = (rowi[j] - nmpc_rt_dot(j, rowi, rowj)) / diag;
        }
    }
    return 0;
}

void NMPC_RT(lower_inverse)(int n, nmpc_rt_real *L, int ldl)
{
    /* Row i of X = L^-1: X_ij = -(sum_{k=j}^{i-1} L_ik X_kj) / L_ii, j ascending, so that
       X_ij overwrites L_ij once no later j needs it. */
    int i, j, k;
    for (i = 0; i < n; ++i) {
        nmpc_rt_real *rowi = L + i * ldl;
        const nmpc_rt_real inv_diag = NMPC_RT_LITERAL(1.0) / rowi[i];
        for (j = 0; j < i; ++j) {
            nmpc_rt_real s = NMPC_RT_LITERAL(0.0);
            for (k = j; k < i; ++k) {
                s += rowi[k] * L[k * ldl + j];
            }
            rowi[j] = -s * inv_diag;
        }
        rowi[i] = inv_diag;
    }
}

void NMPC_RT(matvec)(int m, int n, const nmpc_rt_real *A, int lda, const nmpc_rt_real *x,
                     nmpc_rt_real *y)
{
    int i;
    for (i = 0; i < m; ++i) {
        y[i] = nmpc_rt_dot(n, A + i * lda, x);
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
