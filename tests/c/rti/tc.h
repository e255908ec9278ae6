/*
 * tc.h: the public header of the test controller "tc" (hand-written, for the CTest suite of
 * c_runtime/rti/: the declarations the generator writes into <name>.h, generator/
 * codegen/rti.py's api, for a controller named tc with a 2-step horizon).
 */
#ifndef TC_H
#define TC_H

#include "tc_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Return values of the functions below (see tc_status_message). */
typedef enum {
    TC_STATUS_CERTIFIED = 0, /* certified plan applied */
    TC_STATUS_FALLBACK_SHIFTED = 1, /* fallback: previous certified plan, shifted, applied */
    TC_STATUS_FALLBACK_UNCERTIFIED = 2, /* fallback: uncertified plan applied (failed check, infeasible OCP or budget exit) */
    TC_STATUS_FALLBACK_LAW = 3, /* fallback: fallback law applied (no usable plan) */
    TC_STATUS_NULL_POINTER = -1, /* bad input: a NULL pointer argument */
    TC_STATUS_NON_FINITE_STATE = -2, /* bad input: the state x is not finite */
    TC_STATUS_NON_FINITE_SETPOINT = -3, /* bad input: the set point eta_d is not finite */
    TC_STATUS_NOT_INITIALIZED = -4, /* bad input: the workspace was not set up by init */
    TC_STATUS_SETPOINT_OUT_OF_RANGE = -5, /* bad input: |phi_d| or |theta_d| is not below the angle limit */
    TC_STATUS_ABSURD_RATE = -6, /* bad input: an Euler rate is beyond the plausible bound */
    TC_STATUS_FALLBACK_CTC = 3 /* deprecated: TC_STATUS_FALLBACK_LAW, removed in 0.4.0 */
} tc_status;

/* What one step did (filled by tc_feedback and tc_step). */
typedef struct {
    int status; /* the return value: a TC_STATUS_* code */
    int qp_solves; /* QP subproblems solved this step (linearizations) */
    int qp_iterations; /* active-set iterations, summed over the subproblems */
    int multiplier_steps; /* ellipsoid multiplier values tried after the first, summed */
    int work; /* work units charged on the step's budget ([rti] max_work) */
    int qp_status; /* status of the last subproblem's QCQP (c_runtime/qp/qp.h) */
    tc_real eps; /* terminal set radius of (33) for eta_d */
    tc_real cost; /* cost (11) of the last checked plan's rollout; NaN if none */
    tc_real lam; /* multiplier of the terminal ellipsoid in the last subproblem */
    tc_real terminal_ratio; /* (x_N-x_e)'S(x_N-x_e)/eps^2 of the last checked plan */
    tc_real state_slack; /* slack of the soft subproblem's state rows (units of the bounds); 0 if hard */
    tc_real terminal_slack; /* its terminal violation ||Lq z + cq||^2 - 1 (> 0), 0 if hard or met */
    int cost_decrease_failed; /* 1: the certified plan costs more than the shifted previous one */
#ifdef TC_DISTURBANCE
    tc_real disturbance[TC_NU]; /* d_hat, N m: the estimate of the disturbance torque used this step */
    int disturbance_reset; /* 1: the estimate was not finite and was reset to zero this step */
#endif
} tc_info;

/*
 * The controller's memory, owned by the caller (e.g. static), opaque: set up by
 * tc_init, read and written by the functions below only.
 */
typedef union {
    unsigned char bytes[TC_WORKSPACE_BYTES];
    tc_real align_real; /* aligns the block for the reals and ints inside */
    int align_int;
} tc_workspace;

/*
 * Sets up the workspace (a fresh closed loop). Returns 0, or
 * TC_STATUS_NULL_POINTER.
 */
int tc_init(tc_workspace *ws);

/*
 * RTI preparation, before the state is measured: shifts the last plan (with
 * u_CTC for the last set point appended at its end), predicts the state from
 * the last sample and linearizes and condenses along the shifted plan.
 * Returns 0 or a negative status (nothing done).
 */
int tc_prepare(tc_workspace *ws);

/*
 * RTI feedback for the measured x = [phi, theta, psi, dphi, dtheta, dpsi]
 * (rad, rad/s) and the set point eta_d (rad): the QP with the exact terminal
 * ellipsoid, the nonlinear check of the plan, relinearizations while it is not
 * certified, the fallback ladder. Writes the torque u (N m, |u_i| <= u_max_i)
 * and, if info is not NULL, *info. Returns the status (0: certified plan, > 0:
 * a fallback, < 0: bad input, u set to zero and the workspace unchanged).
 */
int tc_feedback(tc_workspace *ws, const tc_real x[TC_NX], const tc_real eta_d[3], tc_real u[TC_NU], tc_info *info);

/*
 * One sample: tc_prepare(ws) then tc_feedback(ws, x, eta_d, u, info).
 */
int tc_step(tc_workspace *ws, const tc_real x[TC_NX], const tc_real eta_d[3], tc_real u[TC_NU], tc_info *info);

/*
 * A static string describing a status code.
 */
const char *tc_status_message(int status);

/*
 * eta_dot = W(eta)^-1 omega, (1) and (3): the controller's state from the
 * gyro's body rates omega (rad/s) and the Euler angles eta (rad).
 */
void tc_eta_dot_from_body_rates(const tc_real eta[3], const tc_real omega[3], tc_real eta_dot[3]);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* TC_H */
