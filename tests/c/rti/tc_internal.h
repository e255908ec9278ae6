/*
 * tc_internal.h: the workspace layout and the declaration of the constant data of the test
 * controller "tc" (hand-written, for the CTest suite of c_runtime/rti/; the generator writes
 * the same declarations for a real controller from generator/codegen/rti.py's
 * workspace_layout and constant_data: tests/c/test_rti_test_headers.py keeps the two in
 * step). Its macros, the internal ones included, are in tc_config.h.
 */
#ifndef TC_INTERNAL_H
#define TC_INTERNAL_H

#include "tc.h"

/*
 * The layout of tc_workspace (internal: it changes without notice). Set up by
 * tc_init; the tests read it.
 */
typedef struct {
    int initialized; /* 0x4e4d5043 once tc_init has run */
    int has_plan; /* plan holds the plan to continue from (warm start) */
    tc_real plan[TC_NZ]; /* torques u_0..u_{N-1}, N m, row by row */
    int active_size; /* working set of the last QP (warm start) */
    int active_constraint[TC_NZ]; /* constraint numbers, c_runtime/qp/qp.h */
    int active_side[TC_NZ]; /* -1 lower, +1 upper */
    tc_real lam; /* the terminal ellipsoid's multiplier of the last subproblem */
    int start_level; /* relaxation level the next subproblem starts at */
    int resume; /* 1: the next feedback resumes the stopped relaxed QP on this linearization (the solver's factors kept) */
    tc_real resume_eta_d[3]; /* the set point of that QP */
    int has_certified; /* certified_plan is valid for certified_eta_d */
    tc_real certified_plan[TC_NZ]; /* last certified plan, shifted every sample */
    tc_real certified_eta_d[3]; /* set point it was certified for */
    int has_previous; /* previous_x/u hold the last sample */
    tc_real previous_x[TC_NX]; /* state measured at the last sample */
    tc_real previous_u[TC_NU]; /* torque applied at the last sample */
    tc_real previous_eta_d[3]; /* set point of the last sample */
    int has_linearization; /* prepared for this sample */
    tc_real x_lin[TC_NX]; /* initial state of the linearization's rollout */
    tc_real z_bar[TC_NZ]; /* scaled plan u / u_max */
    tc_real x_bar[(TC_N + 1)][TC_NX]; /* rollout of the plan from x_lin */
    tc_real dynamics_A[TC_N][TC_NX * TC_NX]; /* A_k = d x_{k+1} / d x_k, row-major */
    tc_real input_B[TC_N][TC_NX * TC_NU]; /* Bu_k = d x_{k+1} / d u_k diag(u_max), row-major */
    tc_real input_gain[TC_N][TC_NX * TC_NU]; /* LB_k = Lambda_{k+1} Bu_k of the condensing, row-major */
    tc_real omega_bar[(TC_N + 1)][2]; /* omega_x, omega_y along x_bar */
    tc_real omega_jac[(TC_N + 1)][2 * TC_NX]; /* their Jacobians (2 x 6, row-major) */
    tc_real c[(TC_N + 1)][TC_NX]; /* affine parts of the linearized states */
    tc_real qp_H[TC_SOFT_NZ][TC_SOFT_NZ]; /* QP Hessian, lower triangle: the hard QP's in the leading NZ x NZ block, the soft QP's slack last */
    tc_real qp_g[TC_SOFT_NZ]; /* QP gradient (the soft QP's slack price last) */
    tc_real qp_A[TC_SOFT_ROWS][TC_SOFT_NZ]; /* QP rows (phi, theta, omega_x, omega_y at k = 1..N): the hard QP's row i is row 2i; the soft QP's rows 2i (A_i z - s <= ubA_i) and 2i+1 (A_i z + s >= lbA_i), the slack's coefficient last */
    tc_real lbA[TC_NROWS]; /* bounds of the hard QP's rows */
    tc_real ubA[TC_NROWS];
    tc_real soft_lbA[TC_SOFT_ROWS]; /* bounds of the soft QP's rows */
    tc_real soft_ubA[TC_SOFT_ROWS];
    tc_real lb[TC_SOFT_NZ]; /* -1 (the slack: 0) */
    tc_real ub[TC_SOFT_NZ]; /* +1 (the slack: none) */
    tc_real Lq[TC_NELLIPSOID][TC_SOFT_NZ]; /* terminal ellipsoid ||Lq z + cq||^2 <= 1 (the slack's column zero); S_factor_T G_N between prepare and feedback */
    tc_real cq[TC_NELLIPSOID];
    tc_real y_rows[TC_NROWS]; /* multipliers of the rows in the last QP */
    tc_real y_bounds[TC_NZ]; /* multipliers of the bounds in the last QP */
    tc_real stage_angles[16]; /* linearization scratch: the sines and cosines of one RK4 step */
    tc_real cost_to_go[2][TC_NX * TC_NX]; /* condensing scratch: Lambda_{k+1}, Lambda_k */
    tc_real column[2][TC_NX * TC_NU]; /* condensing scratch: G_{k,j}, G_{k+1,j} */
    tc_real candidate[TC_NZ]; /* the shifted previous certified plan (cost check) */
    tc_real rollout[(TC_N + 1)][TC_NX]; /* nonlinear rollout of the last checked plan */
    int trace_count; /* subproblems of the last step, recorded below */
    int trace_qp_status[TC_MAX_LINEARIZATIONS]; /* QCQP status per subproblem */
    int trace_iterations[TC_MAX_LINEARIZATIONS]; /* active-set iterations per subproblem */
    int trace_multiplier_steps[TC_MAX_LINEARIZATIONS]; /* multiplier steps per subproblem */
    int trace_certified[TC_MAX_LINEARIZATIONS]; /* 1 if the plan passed the check, -1 if unchecked */
    int trace_soft[TC_MAX_LINEARIZATIONS]; /* relaxation level: 0 hard, 1 terminal soft, 2 state soft */
    tc_real trace_lam[TC_MAX_LINEARIZATIONS]; /* ellipsoid multiplier per subproblem */
    tc_real trace_terminal_ratio[TC_MAX_LINEARIZATIONS]; /* terminal ratio of the check */
#ifdef TC_DISTURBANCE
    int has_observation; /* observed_x/acted_u hold the last sample */
    int disturbance_reset; /* 1: the last update was not finite, reset to 0 */
    tc_real disturbance[TC_NU]; /* d_hat, N m: the estimate of the disturbance torque */
    tc_real disturbance_lin[TC_NU]; /* the d_hat the linearization was made with */
    tc_real observed_x[TC_NX]; /* the state measured at the last sample */
    tc_real acted_u[TC_NU]; /* the torque that acted over the last sample */
#endif
    tc_real solver_storage[TC_SOLVER_STORAGE]; /* the QP solver's workspace (internal) */
} tc_workspace_layout;

/*
 * The configuration's arrays, written once (tc_data.c) and read by the controller's C
 * (internal: it changes without notice).
 */
typedef struct {
    tc_real gain_K[TC_NU * TC_NX]; /* K of (29), 3x6 row-major: the CTC law's gain */
    tc_real fallback_acceleration[TC_NU]; /* a_i, rad/s^2: the fallback law's braking acceleration, |mu_i| <= a_i */
    tc_real fallback_emergency_acceleration[2]; /* rad/s^2, its roll and pitch braking outside its viable set */
    tc_real u_max[TC_NU]; /* torque bounds (5), N m */
    tc_real inertia[TC_NU]; /* diagonal of J, kg m^2 */
    tc_real terminal_weight[TC_NX * TC_NX]; /* P / delta, the QP's terminal weight */
    tc_real terminal_factor_T[TC_NX * TC_NX]; /* L' with S = L L' (lower Cholesky factor L of the terminal set's shape (30)) */
    tc_real input_hessian[TC_NU * TC_NU]; /* 2 U R U, U = diag(u_max): the torque weight's part of each diagonal block of H */
    tc_real state_slack_weights[TC_N]; /* the slack's weight in the state rows of stage k = 1..N: state_slack_decay^(k-1) */
    int qp_row_end[TC_NROWS]; /* the hard QP's row extents: the rows of stage k are zero from column NU k on */
#ifdef TC_DISTURBANCE
    tc_real weight_R[TC_NU * TC_NU]; /* input weight of (11), 3x3 */
    tc_real observer_gain[TC_NU * TC_NU]; /* L, 3x3: d_hat += L (rate prediction error), N m per rad/s */
    tc_real disturbance_max[TC_NU]; /* d_max, N m: the clamp of d_hat */
#endif
} tc_constant_data;

/* The one definition, in tc_data.c. */
extern const tc_constant_data tc_data;

/* The status codes with their messages, X(code, message) (tc_status_message). */
#define TC_STATUS_MESSAGES(X) \
    X(TC_STATUS_CERTIFIED, "certified plan applied") \
    X(TC_STATUS_FALLBACK_SHIFTED, "fallback: previous certified plan, shifted, applied") \
    X(TC_STATUS_FALLBACK_UNCERTIFIED, "fallback: uncertified plan applied (failed check, infeasible OCP or budget exit)") \
    X(TC_STATUS_FALLBACK_LAW, "fallback: fallback law applied (no usable plan)") \
    X(TC_STATUS_NULL_POINTER, "bad input: a NULL pointer argument") \
    X(TC_STATUS_NON_FINITE_STATE, "bad input: the state x is not finite") \
    X(TC_STATUS_NON_FINITE_SETPOINT, "bad input: the set point eta_d is not finite") \
    X(TC_STATUS_NOT_INITIALIZED, "bad input: the workspace was not set up by init") \
    X(TC_STATUS_SETPOINT_OUT_OF_RANGE, "bad input: |phi_d| or |theta_d| is not below the angle limit") \
    X(TC_STATUS_ABSURD_RATE, "bad input: an Euler rate is beyond the plausible bound")

#endif /* TC_INTERNAL_H */
