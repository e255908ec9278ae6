/*
 * condensing.c: the linearization of the RK4 model along the plan and the condensed QP's
 * parts that do not depend on the measurement (rti_subproblem.linearize); see rti.h.
 *
 * Along the plan (x_bar, z_bar) rolled out from x_lin, with A_k = d x_{k+1} / d x_k and
 * Bu_k = (d x_{k+1} / d u_k) diag(u_max), the linearized states are
 *     x_k(z) = c_k + G_k z,   G_{k+1} = A_k G_k + [0 .. Bu_k .. 0],   G_0 = 0.
 * problem/subproblem.py forms the QP from these sums:
 *     H = 2 [sum_{k=1}^{N-1} G_k'Q G_k + G_N'(P/delta) G_N + blkdiag(U R U)],
 *     g = 2 [sum_{k=1}^{N-1} G_k'Q (c_k - x_e) + G_N'(P/delta)(c_N - x_e)].
 * Here they are evaluated by recursions, the same quantities in O(N^2) instead of O(N^3)
 * operations and without storing G (the sums differ by rounding only): with W_k = Q
 * (k < N), W_N = P/delta, backward
 *     Lambda_N = W_N,  Lambda_k = W_k + A_k' Lambda_{k+1} A_k,  LB_i = Lambda_{i+1} Bu_i,
 * and, block column j by block column, forward along V = G_{k,j} (block j of G_k; zero for
 * k <= j): V = Bu_j at k = j + 1, then V <- A_k V, with
 *     H_{k-1,j} = 2 LB_{k-1}' G_{k,j}  (+ 2 U R U on the diagonal),
 * the rows of stage k from G_{k,j}, and S_factor_T G_{N,j} for the terminal set, since
 * sum_{k>i} G_{k,i}' W_k G_{k,j} = Bu_i' [sum_{k>i} Phi_{k,i+1}' W_k Phi_{k,i+1}] G_{i+1,j}
 * with Phi_{k,m} = A_{k-1} .. A_m. The products are the model's condensing kernels
 * (model_cost_to_go, model_input_gain, model_advance, model_terminal); the gradient and the
 * affine parts c_k follow in feedback_qp.c. With the lag, the Hessian is formed in the basis
 * of the applied torques instead (condense_in_basis: H_w, which the QP factors; H in z is
 * not needed, qp.h); condense then forms the rows and S_factor_T D G_N only.
 */
#include "rti.h"

/* The hard QP's row i is qp_A[2 i] (the soft QP's rows 2i, 2i + 1 share its storage). */
static real *hard_row(workspace *ws, int i)
{
    return ws->qp_A[2 * i];
}

/* A_k V into V_next, and, for block column j of stage k, the H block 2 LB'V into rows
   NU (k - 1) .. of qp_H and the stage's four rows into the hard QP's rows (advance), or
   S_factor_T V into Lq instead of A_k V (terminal, k = N): the kernels write into the
   workspace through these pointers. */
static void advance(workspace *ws, int k, int j, const real V[NXP * NU], real V_next[NXP * NU])
{
    real *rows[ROWS_PER_STAGE];
    int a;
    for (a = 0; a < ROWS_PER_STAGE; ++a) {
        rows[a] = hard_row(ws, ROWS_PER_STAGE * (k - 1) + a) + NU * j;
    }
#ifdef NMPC_RTI_LAG /* no H block: H_w in condense_in_basis */
    model_advance(ws->dynamics_A[k], V, ws->omega_jac[k], V_next, rows);
#else
    real *H_block[NU];
    for (a = 0; a < NU; ++a) {
        H_block[a] = &ws->qp_H[NU * (k - 1) + a][NU * j];
    }
    model_advance(ws->dynamics_A[k], V, ws->input_gain[k - 1], ws->omega_jac[k], V_next,
                  H_block, rows);
#endif
}

static void terminal(workspace *ws, int j, const real V[NXP * NU])
{
    real *TV[NELLIPSOID], *rows[ROWS_PER_STAGE];
    int a;
    for (a = 0; a < NELLIPSOID; ++a) {
        TV[a] = &ws->Lq[a][NU * j];
    }
    for (a = 0; a < ROWS_PER_STAGE; ++a) {
        rows[a] = hard_row(ws, ROWS_PER_STAGE * (N - 1) + a) + NU * j;
    }
#ifdef NMPC_RTI_LAG /* TV = S_factor_T D V, D of the linearization's set point; the angle
                       rows the stopping points' (subproblem.stop_row); no H block */
    real lead[2];
    lead[0] = stop_lead(ws->x_bar[N], 0);
    lead[1] = stop_lead(ws->x_bar[N], 1);
    model_terminal(V, ws->omega_jac[N], ws->terminal_map, lead, TV, rows);
#else
    real *H_block[NU];
    for (a = 0; a < NU; ++a) {
        H_block[a] = &ws->qp_H[NU * (N - 1) + a][NU * j];
    }
    model_terminal(V, ws->input_gain[N - 1], ws->omega_jac[N], TV, H_block, rows);
#endif
}

/* Block column by block column, V = G_{k,j} forward from G_{j+1,j} = Bu_j: the stages' rows
   and S_factor_T (D) G_N, and without the lag the H blocks 2 LB'V (advance, terminal). */
static void sweep_columns(workspace *ws)
{
    int j, k;
    for (j = 0; j < N; ++j) {
        const real *V = ws->input_B[j]; /* G_{j+1,j} */
        real *V_next = ws->column[0];
        for (k = j + 1; k < N; ++k) {
            advance(ws, k, j, V, V_next);
            V = V_next;
            V_next = V_next == ws->column[0] ? ws->column[1] : ws->column[0];
        }
        terminal(ws, j, V);
    }
}

#ifdef NMPC_RTI_LAG
/* The QP rows and S_factor_T D G_N (into Lq, scaled in feedback_qp); the Hessian follows in
   the basis of the applied torques (condense_in_basis). */
NOINLINE static void condense(workspace *ws)
{
    sweep_columns(ws);
}
#else
/* H (lower triangle), the QP rows and S_factor_T G_N (into Lq, scaled in feedback_qp). The
   rows of stage k are zero on the torques from stage k on: init wrote those zeros once. */
NOINLINE static void condense(workspace *ws)
{
    real *Lambda = ws->cost_to_go[0], *Lambda_prev = ws->cost_to_go[1];
    int i, k, a, b;
    copy(NXP * NXP, DATA.terminal_weight, Lambda);
    for (i = N - 1; i >= 0; --i) {
        model_input_gain(Lambda, ws->input_B[i], ws->input_gain[i]);
        if (i > 0) {
            real *swap;
            model_cost_to_go(Lambda, ws->dynamics_A[i], Lambda_prev);
            swap = Lambda;
            Lambda = Lambda_prev;
            Lambda_prev = swap;
        }
    }
    sweep_columns(ws);
    for (k = 0; k < N; ++k) { /* + 2 U R U on the diagonal blocks */
        for (a = 0; a < NU; ++a) {
            for (b = 0; b < NU; ++b) {
                ws->qp_H[NU * k + a][NU * k + b] += DATA.input_hessian[a * NU + b];
            }
        }
    }
}
#endif

#ifdef NMPC_RTI_LAG
/* block (i, m) of qp_H_w += B (i > m), its lower triangle (i = m); fixed trip counts, so
   that the compiler unrolls them. */
static inline void add_block(workspace *ws, int i, int m, const real B[NU * NU])
{
    int a, b;
    for (a = 0; a < NU; ++a) {
        real *row = &ws->qp_H_w[NU * i + a][NU * m];
        if (i > m) {
            for (b = 0; b < NU; ++b) {
                row[b] += B[a * NU + b];
            }
        } else {
            for (b = 0; b <= a; ++b) {
                row[b] += B[a * NU + b];
            }
        }
    }
}

/*
 * With the lag, the Hessian in the basis of the applied torques, H_w = T'HT (lower triangle,
 * problem/lag_basis.py), and S_factor_T D G^w_N into Lq_w (scaled in feedback_qp), formed in
 * w: from the columns G^w_{k,m} = G_{k,m} T_mm + G_{k,m+1} T_{m+1,m} of d x_k / d w, stage by
 * stage (G^w_{m+1,m} = Bu_m T_mm, G^w_{m+2,m} = A_{m+1} G^w_{m+1,m} + Bu_{m+1} T_{m+1,m},
 * then G^w_{k+1,m} = A_k G^w_{k,m}), as
 *     H_w = T' blkdiag(2 U R U) T + 2 sum_{k=1}^{N-1} G^w_k'Q G^w_k + 2 G^w_N' D'(P/delta)D G^w_N,
 * so that the stiff H's rounding never enters H_w (lag_qp.condense_in_basis is this loop).
 * V[m] points at the block of column m (in basis_column or the spare ws->column[0]): a
 * propagated block goes to the spare, which then takes the old block's place.
 */
NOINLINE static void condense_in_basis(workspace *ws)
{
    real *Lambda = ws->cost_to_go[0];
    real block[NU * NU];
    real *TV[NELLIPSOID];
    real *V[N];
    real *spare = ws->column[0];
    int k, i, m, a;
    for (i = 0; i < NZ; ++i) {
        copy(i + 1, DATA.basis_input_hessian + i * NZ, ws->qp_H_w[i]);
    }
    for (m = 0; m < N; ++m) {
        V[m] = ws->basis_column[m];
    }
    for (k = 1; k <= N; ++k) {
        for (m = 0; m < k; ++m) {
            real *old = V[m];
            if (m == k - 1) {
                model_basis_start(ws->input_B[m], DATA.basis_diagonal + NU * m, V[m]);
                continue;
            }
            if (m == k - 2) {
                model_basis_second(ws->dynamics_A[k - 1], old, ws->input_B[k - 1],
                                   DATA.basis_subdiagonal + NU * m, spare);
            } else {
                model_propagate(ws->dynamics_A[k - 1], old, spare);
            }
            V[m] = spare;
            spare = old;
        }
        for (i = 0; i < k && k < N; ++i) {
            for (m = 0; m <= i; ++m) {
                model_stage_gram(V[i], V[m], block);
                add_block(ws, i, m, block);
            }
        }
    }
    model_terminal_weight(ws->terminal_map, Lambda);
    for (m = 0; m < N; ++m) {
        model_weigh(Lambda, V[m], spare);
        for (i = m; i < N; ++i) {
            model_terminal_gram(V[i], spare, block);
            add_block(ws, i, m, block);
        }
        for (a = 0; a < NELLIPSOID; ++a) {
            TV[a] = &ws->Lq_w[a][NU * m];
        }
        model_terminal_factor(V[m], ws->terminal_map, TV);
    }
}
#endif

/* x_next = RK4(x, u), A = d x_next / d x, Bu = (d x_next / d u) diag(u_max), row-major, and
   the rate constraint's omega_xy and Omega at x; the step's sines and cosines first
   (model_rk4_angles, into angles), so that the large model_rk4_jacobians calls no libm
   function (a leaf: the stack bound). */
static void rk4_jacobians(const real x[NXP], const real u[NU], real angles[], real x_next[NXP],
                          real A[NXP * NXP], real Bu[NXP * NU], real omega_xy[2],
                          real Omega[2 * NXP])
{
    model_rk4_angles(x, u, angles);
    model_rk4_jacobians(x, u, angles, x_next, A, Bu, omega_xy, Omega);
}

/*
 * The torques of the stages from ctc_from on become the saturated CTC law (for eta_d) at
 * their state on the way: ctc_from = N - 1 appends u_CTC to a shifted plan (the paper's
 * candidate), 0 makes the initial CTC plan, N keeps the plan.
 */
NOINLINE void NMPC_RT(rti_linearize)(workspace *ws, const real x_lin[NXP], int ctc_from,
                                     const real eta_d[3])
{
    real v[NU];
    int k, j;
    copy(NXP, x_lin, ws->x_lin);
    copy(NXP, x_lin, ws->x_bar[0]);
#ifdef NMPC_RTI_DISTURBANCE
    copy(NU, ws->disturbance, ws->disturbance_lin);
#endif
#ifdef NMPC_RTI_LAG
    model_terminal_map(eta_d, ws->terminal_map);
#endif
    for (k = 0; k < N; ++k) {
        if (k >= ctc_from) {
            saturated_ctc(ws, ws->x_bar[k], eta_d, ws->plan + NU * k);
        }
        rk4_jacobians(ws->x_bar[k], net_torque(ws, ws->plan + NU * k, v), ws->stage_angles,
                      ws->x_bar[k + 1], ws->dynamics_A[k], ws->input_B[k], ws->omega_bar[k],
                      ws->omega_jac[k]);
    }
    model_rate_constraint(ws->x_bar[N], ws->omega_bar[N], ws->omega_jac[N]);
    for (j = 0; j < NZ; ++j) {
        ws->z_bar[j] = ws->plan[j] / DATA.u_max[j % NU];
    }
    condense(ws);
#ifdef NMPC_RTI_LAG
    condense_in_basis(ws);
#endif
}
