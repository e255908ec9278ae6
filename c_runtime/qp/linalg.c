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
        for (i = j + 1; i + 1 < n; i += 2) { /* two rows per pass over row j */
            nmpc_rt_real *rowi = A + i * lda;
            nmpc_rt_real *rowi1 = rowi + lda;
            nmpc_rt_real s0, s1;
            nmpc_rt_dot2(j, rowi, rowi1, rowj, &s0, &s1);
            rowi[j] = (rowi[j] - s0) / diag;
            rowi1[j] = (rowi1[j] - s1) / diag;
        }
        if (i < n) {
            nmpc_rt_real *rowi = A + i * lda;
            rowi[j] = (rowi[j] - nmpc_rt_dot(j, rowi, rowj)) / diag;
        }
    }
    return 0;
}

void NMPC_RT(lower_inverse)(int n, nmpc_rt_real *L, int ldl, nmpc_rt_real *work)
{
    /* Column j of X = L^-1 solves L x = e_j: x_i = 0 (i < j), x_j = 1 / L_jj,
       x_i = -(sum_{k=j}^{i-1} L_ik x_k) / L_ii. It needs columns >= j of L only, so it
       overwrites column j once computed. */
    int i, j;
    for (j = 0; j < n; ++j) {
        work[j] = NMPC_RT_LITERAL(1.0) / L[j * ldl + j];
        for (i = j + 1; i < n; ++i) {
            const nmpc_rt_real *rowi = L + i * ldl;
            work[i] = -nmpc_rt_dot(i - j, rowi + j, work + j) / rowi[i];
        }
        for (i = j; i < n; ++i) {
            L[i * ldl + j] = work[i];
        }
    }
}

void NMPC_RT(cholesky_update)(int n, nmpc_rt_real *L, int ldl, nmpc_rt_real *x)
{
    /* Column k: the rotation of (L_kk, x_k) to (r, 0), c = r / L_kk, s = x_k / L_kk, applied
       to the rest of the column (divided by c: times 1 / c = L_kk / r) and of x. */
    int i, k;
    for (k = 0; k < n; ++k) {
        nmpc_rt_real r, c, s, c_inverse;
        if (x[k] == NMPC_RT_LITERAL(0.0)) {
            continue;
        }
        r = nmpc_rt_givens_norm(L[k * ldl + k], x[k]);
        c = r / L[k * ldl + k];
        s = x[k] / L[k * ldl + k];
        c_inverse = L[k * ldl + k] / r;
        L[k * ldl + k] = r;
        for (i = k + 1; i < n; ++i) {
            nmpc_rt_real *l = L + i * ldl + k;
            *l = (*l + s * x[i]) * c_inverse;
            x[i] = c * x[i] - s * *l;
        }
    }
}

/* The rotation of (L_kk, x_k) to (r, 0) of cholesky_update: c, s and 1 / c; L_kk <- r. */
static void update_rotation(nmpc_rt_real *diagonal, nmpc_rt_real x, nmpc_rt_real *c,
                            nmpc_rt_real *s, nmpc_rt_real *c_inverse)
{
    const nmpc_rt_real r = nmpc_rt_givens_norm(*diagonal, x);
    *c = r / *diagonal;
    *s = x / *diagonal;
    *c_inverse = *diagonal / r;
    *diagonal = r;
}

void NMPC_RT(cholesky_update_pair)(int n, nmpc_rt_real *L, int ldl, nmpc_rt_real *x,
                                   nmpc_rt_real *y)
{
    /* Column k: x's rotation, then y's (with L_kk and the column as x's left them); the
       column's entries are loaded and stored once for both. Update y at column k reads
       only column k after x's update of it, and x's and y's own entries: the numbers of
       cholesky_update with x, then with y. */
    int i, k;
    for (k = 0; k < n; ++k) {
        nmpc_rt_real cx = NMPC_RT_LITERAL(1.0), sx = NMPC_RT_LITERAL(0.0);
        nmpc_rt_real cy = NMPC_RT_LITERAL(1.0), sy = NMPC_RT_LITERAL(0.0);
        nmpc_rt_real ix = NMPC_RT_LITERAL(1.0), iy = NMPC_RT_LITERAL(1.0);
        const int rotate_x = x[k] != NMPC_RT_LITERAL(0.0);
        int rotate_y;
        if (rotate_x) {
            update_rotation(L + k * ldl + k, x[k], &cx, &sx, &ix);
        }
        rotate_y = y[k] != NMPC_RT_LITERAL(0.0);
        if (rotate_y) {
            update_rotation(L + k * ldl + k, y[k], &cy, &sy, &iy);
        }
        if (rotate_x && rotate_y) {
            for (i = k + 1; i < n; ++i) {
                nmpc_rt_real *l = L + i * ldl + k;
                const nmpc_rt_real xi = x[i], yi = y[i];
                const nmpc_rt_real lx = (*l + sx * xi) * ix;
                const nmpc_rt_real ly = (lx + sy * yi) * iy;
                x[i] = cx * xi - sx * lx;
                y[i] = cy * yi - sy * ly;
                *l = ly;
            }
        } else if (rotate_x || rotate_y) {
            nmpc_rt_real *v = rotate_x ? x : y;
            const nmpc_rt_real c = rotate_x ? cx : cy, s = rotate_x ? sx : sy;
            const nmpc_rt_real c_inverse = rotate_x ? ix : iy;
            for (i = k + 1; i < n; ++i) {
                nmpc_rt_real *l = L + i * ldl + k;
                const nmpc_rt_real vi = v[i];
                const nmpc_rt_real lv = (*l + s * vi) * c_inverse;
                v[i] = c * vi - s * lv;
                *l = lv;
            }
        }
    }
}

void NMPC_RT(matvec)(int m, int n, const nmpc_rt_real *A, int lda, const nmpc_rt_real *x,
                     nmpc_rt_real *y)
{
    int i;
    for (i = 0; i + 1 < m; i += 2) { /* two rows per pass over x */
        nmpc_rt_dot2(n, A + i * lda, A + (i + 1) * lda, x, y + i, y + i + 1);
    }
    if (i < m) {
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
