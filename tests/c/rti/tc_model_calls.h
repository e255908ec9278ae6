/*
 * tc_model_calls.h: the test model of the test controller "tc", hand-written with the
 * signatures of a generated <name>_model_calls.h (the wrappers of the CasADi functions):
 * the Euler-angle double integrator, linear and exact,
 *     x_next = A x + B u,  A = [I, dt I; 0, I],  B = [dt^2/2 J^-1; dt J^-1],
 * body rates = Euler rates (omega_xy = x[3..4]), and the CTC law
 * u = J (K_ANGLE (eta - eta_d) + K_RATE eta_dot) (its terms: W = I, b = 0). The condensing
 * kernels are the products of stage_functions.condensing_kernels written out by hand
 * (matrices row-major).
 */
#ifndef TC_MODEL_CALLS_H
#define TC_MODEL_CALLS_H

#include "tc_config.h"


static inline void tc_model_product(int rows, int inner, int columns, const tc_real *M,
                                    int transposed, const tc_real *V, tc_real *out)
{ /* out = M V, or M' V (M stored inner x rows) when transposed */
    int i, j, k;
    for (i = 0; i < rows; ++i) {
        for (j = 0; j < columns; ++j) {
            tc_real s = 0;
            for (k = 0; k < inner; ++k) {
                s += (transposed ? M[k * rows + i] : M[i * inner + k]) * V[k * columns + j];
            }
            out[i * columns + j] = s;
        }
    }
}

/* A and Bu = B diag(u_max) of the test model. */
static inline void tc_model_matrices(tc_real A[TC_NX * TC_NX], tc_real Bu[TC_NX * TC_NU])
{
    static const tc_real inertia[TC_NU] = TC_INERTIA;
    static const tc_real u_max[TC_NU] = TC_U_MAX;
    const tc_real dt = TC_SAMPLE_TIME;
    int i;
    for (i = 0; i < TC_NX * TC_NX; ++i) {
        A[i] = 0;
    }
    for (i = 0; i < TC_NX * TC_NU; ++i) {
        Bu[i] = 0;
    }
    for (i = 0; i < TC_NX; ++i) {
        A[i * TC_NX + i] = TC_LIT(1.0);
    }
    for (i = 0; i < TC_NU; ++i) {
        A[i * TC_NX + 3 + i] = dt;
        Bu[i * TC_NU + i] = TC_LIT(0.5) * dt * dt / inertia[i] * u_max[i];
        Bu[(3 + i) * TC_NU + i] = dt / inertia[i] * u_max[i];
    }
}

static inline void model_rk4(const tc_real *x, const tc_real *u, tc_real *x_next)
{
    static const tc_real inertia[TC_NU] = TC_INERTIA;
    const tc_real dt = TC_SAMPLE_TIME;
    int i;
    for (i = 0; i < TC_NU; ++i) {
        const tc_real a = u[i] / inertia[i];
        x_next[i] = x[i] + dt * x[3 + i] + TC_LIT(0.5) * dt * dt * a;
        x_next[3 + i] = x[3 + i] + dt * a;
    }
}

static inline void model_rk4_angles(const tc_real *x, const tc_real *u, tc_real *t)
{ /* the test model has no trigonometry: t stays unused */
    (void)x;
    (void)u;
    t[0] = 0;
}

static inline void model_rate_constraint(const tc_real *x, tc_real *omega_xy,
                                         tc_real *jacobian);

static inline void model_rk4_jacobians(const tc_real *x, const tc_real *u, const tc_real *t,
                                       tc_real *x_next, tc_real *A, tc_real *Bu,
                                       tc_real *omega_xy, tc_real *Omega)
{
    (void)t;
    model_rk4(x, u, x_next);
    tc_model_matrices(A, Bu);
    model_rate_constraint(x, omega_xy, Omega);
}

static inline void model_cost_to_go(const tc_real *Lambda_next, const tc_real *A,
                                    tc_real *Lambda)
{ /* Lambda = Q + A' Lambda_next A */
    static const tc_real Q[TC_NX * TC_NX] = TC_Q;
    tc_real LA[TC_NX * TC_NX];
    int i;
    tc_model_product(TC_NX, TC_NX, TC_NX, Lambda_next, 0, A, LA);
    tc_model_product(TC_NX, TC_NX, TC_NX, A, 1, LA, Lambda);
    for (i = 0; i < TC_NX * TC_NX; ++i) {
        Lambda[i] += Q[i];
    }
}

static inline void model_input_gain(const tc_real *Lambda_next, const tc_real *Bu,
                                    tc_real *LB)
{ /* LB = Lambda_next Bu */
    tc_model_product(TC_NX, TC_NX, TC_NU, Lambda_next, 0, Bu, LB);
}

/* H_block[a] = row a of 2 LB'V; rows[a] = the stage's rows of V (angles over ANGLE_MAX, the
   rate rows Omega V over RATE_MAX). */
static inline void tc_model_blocks(const tc_real *V, const tc_real *LB, const tc_real *Omega,
                                   tc_real *const H_block[3], tc_real *const rows[4])
{
    tc_real coupling[TC_NU * TC_NU], rates[2 * TC_NU];
    int a, b;
    tc_model_product(TC_NU, TC_NX, TC_NU, LB, 1, V, coupling);
    tc_model_product(2, TC_NX, TC_NU, Omega, 0, V, rates);
    for (a = 0; a < TC_NU; ++a) {
        for (b = 0; b < TC_NU; ++b) {
            H_block[a][b] = TC_LIT(2.0) * coupling[a * TC_NU + b];
        }
    }
    for (b = 0; b < TC_NU; ++b) {
        rows[0][b] = V[0 * TC_NU + b] / TC_ANGLE_MAX;
        rows[1][b] = V[1 * TC_NU + b] / TC_ANGLE_MAX;
        rows[2][b] = rates[0 * TC_NU + b] / TC_RATE_MAX;
        rows[3][b] = rates[1 * TC_NU + b] / TC_RATE_MAX;
    }
}

static inline void model_advance(const tc_real *A, const tc_real *V, const tc_real *LB,
                                 const tc_real *Omega, tc_real *V_next,
                                 tc_real *const H_block[3], tc_real *const rows[4])
{
    tc_model_product(TC_NX, TC_NX, TC_NU, A, 0, V, V_next);
    tc_model_blocks(V, LB, Omega, H_block, rows);
}

static inline void model_terminal(const tc_real *V, const tc_real *LB, const tc_real *Omega,
                                  tc_real *const TV[6], tc_real *const H_block[3],
                                  tc_real *const rows[4])
{ /* TV[a] = row a of S_factor_T V */
    static const tc_real T[TC_NX * TC_NX] = TC_S_FACTOR_T;
    tc_real product[TC_NX * TC_NU];
    int a, b;
    tc_model_product(TC_NX, TC_NX, TC_NU, T, 0, V, product);
    for (a = 0; a < TC_NX; ++a) {
        for (b = 0; b < TC_NU; ++b) {
            TV[a][b] = product[a * TC_NU + b];
        }
    }
    tc_model_blocks(V, LB, Omega, H_block, rows);
}

static inline void model_affine_step(const tc_real *A, const tc_real *Bu, const tc_real *d,
                                     const tc_real *w, tc_real *d_next)
{ /* d_next = A d - Bu w */
    tc_real Bw[TC_NX];
    int i;
    tc_model_product(TC_NX, TC_NX, 1, A, 0, d, d_next);
    tc_model_product(TC_NX, TC_NU, 1, Bu, 0, w, Bw);
    for (i = 0; i < TC_NX; ++i) {
        d_next[i] -= Bw[i];
    }
}

static inline void model_gradient_step(const tc_real *A, const tc_real *rho_next,
                                       const tc_real *t, tc_real *rho)
{ /* rho = Q t + A' rho_next */
    static const tc_real Q[TC_NX * TC_NX] = TC_Q;
    tc_real Qt[TC_NX];
    int i;
    tc_model_product(TC_NX, TC_NX, 1, A, 1, rho_next, rho);
    tc_model_product(TC_NX, TC_NX, 1, Q, 0, t, Qt);
    for (i = 0; i < TC_NX; ++i) {
        rho[i] += Qt[i];
    }
}

static inline void model_input_gradient(const tc_real *Bu, const tc_real *rho_next,
                                        tc_real *g)
{ /* g = 2 Bu' rho_next */
    int i;
    tc_model_product(TC_NU, TC_NX, 1, Bu, 1, rho_next, g);
    for (i = 0; i < TC_NU; ++i) {
        g[i] *= TC_LIT(2.0);
    }
}

static inline void model_terminal_gradient(const tc_real *e, tc_real *rho)
{ /* rho = (P/delta) e */
    static const tc_real P_over_delta[TC_NX * TC_NX] = TC_P_OVER_DELTA;
    tc_model_product(TC_NX, TC_NX, 1, P_over_delta, 0, e, rho);
}

static inline void model_stage_cost(const tc_real *e, const tc_real *u, tc_real *cost)
{ /* cost = e'Q e + u'R u */
    static const tc_real Q[TC_NX * TC_NX] = TC_Q;
    static const tc_real R[TC_NU * TC_NU] = TC_R;
    tc_real Qe[TC_NX], Ru[TC_NU];
    int i;
    tc_model_product(TC_NX, TC_NX, 1, Q, 0, e, Qe);
    tc_model_product(TC_NU, TC_NU, 1, R, 0, u, Ru);
    *cost = 0;
    for (i = 0; i < TC_NX; ++i) {
        *cost += e[i] * Qe[i];
    }
    for (i = 0; i < TC_NU; ++i) {
        *cost += u[i] * Ru[i];
    }
}

/* e'M e for a 6x6 row-major M. */
static inline tc_real tc_model_quadratic(const tc_real *M, const tc_real *e)
{
    tc_real Me[TC_NX], s = 0;
    int i;
    tc_model_product(TC_NX, TC_NX, 1, M, 0, e, Me);
    for (i = 0; i < TC_NX; ++i) {
        s += e[i] * Me[i];
    }
    return s;
}

static inline void model_terminal_cost(const tc_real *e, tc_real *cost)
{
    static const tc_real P[TC_NX * TC_NX] = TC_P;
    *cost = tc_model_quadratic(P, e);
}

static inline void model_terminal_measure(const tc_real *e, tc_real *measure)
{
    static const tc_real S[TC_NX * TC_NX] = TC_S;
    *measure = tc_model_quadratic(S, e);
}

static inline void model_rate_constraint(const tc_real *x, tc_real *omega_xy,
                                         tc_real *jacobian)
{
    int i;
    for (i = 0; i < 2 * TC_NX; ++i) {
        jacobian[i] = 0;
    }
    omega_xy[0] = x[3];
    omega_xy[1] = x[4];
    jacobian[0 * TC_NX + 3] = TC_LIT(1.0);
    jacobian[1 * TC_NX + 4] = TC_LIT(1.0);
}

static inline void model_ctc(const tc_real *x, const tc_real *eta_d, tc_real *u)
{
    static const tc_real inertia[TC_NU] = TC_INERTIA;
    int i;
    for (i = 0; i < TC_NU; ++i) {
        u[i] = inertia[i] * (TC_K_ANGLE * (x[i] - eta_d[i]) + TC_K_RATE * x[3 + i]);
    }
}

static inline void model_ctc_terms(const tc_real *x, tc_real *W, tc_real *b)
{ /* the test model's u = J mu: W = I, b = 0 */
    int i;
    (void)x;
    for (i = 0; i < TC_NU * TC_NU; ++i) {
        W[i] = i % (TC_NU + 1) == 0 ? TC_LIT(1.0) : 0;
    }
    for (i = 0; i < TC_NU; ++i) {
        b[i] = 0;
    }
}

static inline void model_body_rates(const tc_real *x, tc_real *omega)
{
    int i;
    for (i = 0; i < 3; ++i) {
        omega[i] = x[3 + i];
    }
}

static inline void model_eta_dot_from_rates(const tc_real *eta, const tc_real *omega,
                                            tc_real *eta_dot)
{
    int i;
    (void)eta;
    for (i = 0; i < 3; ++i) {
        eta_dot[i] = omega[i];
    }
}

#endif /* TC_MODEL_CALLS_H */
