/*
 * api.c: the controller's functions (declared in <name>.h): init, prepare, feedback, step,
 * status_message, eta_dot_from_body_rates; the checks of the input and the refusal of bad
 * input (u = 0, the workspace untouched); see rti.h.
 *   prepare:  shift the last plan by one sample with u_CTC (for the last set point)
 *             appended at the end of its rollout, and linearize and condense the RK4 model
 *             along the shifted plan from the predicted state (the last state and torque
 *             through RK4): everything before x is measured; the QP's working set is kept
 *             as it is, unshifted (docs/method.md §8.1);
 *   feedback: the checks, (with a [disturbance] table) the observer's update of d_hat
 *             (observer.c), then the subproblems and the fallback ladder (ladder.c).
 */
#include "rti.h"

#include <stddef.h>

/* The layout must fit the public, opaque block, with no stricter alignment: the block is a
   union of unsigned char[<NAME>_WORKSPACE_BYTES] with a real and an int, and the layout's
   members are reals and ints only. */
typedef struct {
    char c;
    workspace w;
} workspace_alignment;
typedef struct {
    char c;
    NMPC_API(workspace) w;
} public_alignment;
NMPC_RTI_CHECK(sizeof(workspace) <= sizeof(NMPC_API(workspace)), workspace_fits);
NMPC_RTI_CHECK(offsetof(workspace_alignment, w) <= offsetof(public_alignment, w),
               workspace_alignment_fits);
NMPC_RTI_CHECK(sizeof(solver_state) <= sizeof(((workspace *)0)->solver_storage),
               solver_storage_is_large_enough);
NMPC_RTI_CHECK(sizeof(real) == sizeof(nmpc_rt_real), one_real_type);

static int all_finite(int n, const real *v)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static int check_workspace(const workspace *ws)
{
    if (ws == 0) {
        return NMPC_CONFIG(STATUS_NULL_POINTER);
    }
    return ws->initialized == INITIALIZED ? 0 : NMPC_CONFIG(STATUS_NOT_INITIALIZED);
}

static int check_inputs(const workspace *ws, const real x[NX], const real eta_d[3],
                        const real u[NU])
{
    const int status = check_workspace(ws);
    int i;
    if (status != 0) {
        return status;
    }
    if (x == 0 || eta_d == 0 || u == 0) {
        return NMPC_CONFIG(STATUS_NULL_POINTER);
    }
    if (!all_finite(NX, x)) {
        return NMPC_CONFIG(STATUS_NON_FINITE_STATE);
    }
    if (!all_finite(3, eta_d)) {
        return NMPC_CONFIG(STATUS_NON_FINITE_SETPOINT);
    }
    /* (33) needs |phi_d|, |theta_d| < phi_max: on or beyond it, no terminal set exists. */
    if (!(ABS(eta_d[0]) < NMPC_CONFIG(ANGLE_MAX)) || !(ABS(eta_d[1]) < NMPC_CONFIG(ANGLE_MAX))) {
        return NMPC_CONFIG(STATUS_SETPOINT_OUT_OF_RANGE);
    }
    for (i = 3; i < NX; ++i) {
        if (!(ABS(x[i]) < NMPC_CONFIG(RATE_INPUT_MAX))) {
            return NMPC_CONFIG(STATUS_ABSURD_RATE);
        }
    }
    return 0;
}

/* Bad input: u = 0 (when it can be written), *info says why, the workspace is unchanged. */
static int refuse(int status, real u[NU], info_t *info)
{
    if (u != 0) {
        fill(NU, LIT(0.0), u);
    }
    if (info != 0) {
        info->status = status;
        info->qp_solves = 0;
        info->qp_iterations = 0;
        info->multiplier_steps = 0;
        info->qp_status = 0;
        info->eps = LIT(0.0);
        info->cost = (real)NAN;
        info->lam = LIT(0.0);
        info->terminal_ratio = (real)NAN;
        info->state_slack = LIT(0.0);
        info->terminal_slack = LIT(0.0);
        info->cost_decrease_failed = 0;
#ifdef NMPC_RTI_DISTURBANCE
        fill(NU, LIT(0.0), info->disturbance);
        info->disturbance_reset = 0;
#endif
    }
    return status;
}

int NMPC_API(init)(NMPC_API(workspace) *public_ws)
{
    workspace *ws = layout_of(public_ws);
    int i;
    if (ws == 0) {
        return NMPC_CONFIG(STATUS_NULL_POINTER);
    }
    ws->has_plan = 0;
    ws->active_size = 0;
    ws->lam = LIT(0.0);
    ws->start_level = HARD;
    ws->has_certified = 0;
    ws->has_previous = 0;
    ws->has_linearization = 0;
    ws->trace_count = 0;
    fill(NZ, LIT(0.0), ws->plan);
    fill(NZ, LIT(0.0), ws->certified_plan);
#ifdef NMPC_RTI_DISTURBANCE
    ws->has_observation = 0; /* the estimate starts at zero */
    ws->disturbance_reset = 0;
    fill(NU, LIT(0.0), ws->disturbance);
    fill(NU, LIT(0.0), ws->disturbance_lin);
#endif
    /* The QP storage's constant entries: the rows' structural zeros (condense), the bounds,
       and the slack's row and column of the soft subproblem (soft_subproblem). */
    fill(SOFT_ROWS * SOFT_NZ, LIT(0.0), &ws->qp_A[0][0]);
    fill(NZ, LIT(-1.0), ws->lb);
    fill(NZ, LIT(1.0), ws->ub);
    ws->lb[NZ] = LIT(0.0);
    ws->ub[NZ] = NMPC_RT_QP_INF;
    fill(SOFT_NZ, LIT(0.0), ws->qp_H[NZ]);
    ws->qp_H[NZ][NZ] = NMPC_CONFIG(SLACK_HESSIAN);
    ws->qp_g[NZ] = NMPC_CONFIG(STATE_PENALTY);
    for (i = 0; i < NROWS; ++i) {
        ws->qp_A[2 * i][NZ] = LIT(-1.0);
        ws->qp_A[2 * i + 1][NZ] = LIT(1.0);
    }
    for (i = 0; i < NELLIPSOID; ++i) {
        ws->Lq[i][NZ] = LIT(0.0);
    }
    ws->initialized = INITIALIZED;
    return 0;
}

int NMPC_API(prepare)(NMPC_API(workspace) *public_ws)
{
    workspace *ws = layout_of(public_ws);
    real x_pred[NX];
    int k;
    const int status = check_workspace(ws);
    if (status != 0) {
        return status;
    }
    ws->has_linearization = 0;
    if (!ws->has_plan || !ws->has_previous) {
        return 0;
    }
    predict(ws, ws->previous_x, ws->previous_u, x_pred);
    for (k = 0; k + 1 < N; ++k) { /* plan <- plan[1:], u_CTC appended by linearize */
        copy(NU, ws->plan + NU * (k + 1), ws->plan + NU * k);
    }
    NMPC_RT(rti_linearize)(ws, x_pred, N - 1, ws->previous_eta_d);
    ws->has_linearization = 1;
    return 0;
}

/* The state and the set point are kept where the next sample's prepare reads them (the
   inputs may alias u); the feedback proper is in ladder.c (its frame not stacked on this
   one's copies: the stack bound). */
int NMPC_API(feedback)(NMPC_API(workspace) *public_ws, const real x[NX], const real eta_d[3],
                       real u[NU], info_t *info)
{
    workspace *ws = layout_of(public_ws);
    const int status = check_inputs(ws, x, eta_d, u);
    int result;
    if (status != 0) {
        return refuse(status, u, info);
    }
    copy(NX, x, ws->previous_x);
    copy(3, eta_d, ws->previous_eta_d);
#ifdef NMPC_RTI_DISTURBANCE
    NMPC_RT(rti_observe)(ws, ws->previous_x);
#endif
#if NMPC_CONFIG(INPUT_DELAY_STEPS)
    {
        /* The torque computed now takes effect one sample later: plan from the state then,
           predicted with the torque in flight (zero before the first one). */
        real in_flight[NU] = {0};
        real x_then[NX];
        if (ws->has_previous) {
            copy(NU, ws->previous_u, in_flight);
        }
        predict(ws, ws->previous_x, in_flight, x_then);
        copy(NX, x_then, ws->previous_x);
#ifdef NMPC_RTI_DISTURBANCE
        copy(NU, in_flight, ws->acted_u); /* what acts over the coming sample */
#endif
    }
#endif
    result = NMPC_RT(rti_feedback)(ws, ws->previous_x, ws->previous_eta_d, u, info);
#if defined(NMPC_RTI_DISTURBANCE) && !NMPC_CONFIG(INPUT_DELAY_STEPS)
    copy(NU, ws->previous_u, ws->acted_u); /* the torque applied now acts over the sample */
#endif
    return result;
}

int NMPC_API(step)(NMPC_API(workspace) *ws, const real x[NX], const real eta_d[3], real u[NU],
                   info_t *info)
{
    const int status = check_inputs(layout_of(ws), x, eta_d, u);
    if (status != 0) {
        return refuse(status, u, info);
    }
    (void)NMPC_API(prepare)(ws);
    return NMPC_API(feedback)(ws, x, eta_d, u, info);
}

#define NMPC_RTI_MESSAGE_CASE(code, message) \
    case code:                               \
        return message;

const char *NMPC_API(status_message)(int status)
{
    switch (status) {
        NMPC_CONFIG(STATUS_MESSAGES)(NMPC_RTI_MESSAGE_CASE)
    default:
        return "unknown status";
    }
}

void NMPC_API(eta_dot_from_body_rates)(const real eta[3], const real omega[3], real eta_dot[3])
{
    real result[3];
    if (eta == 0 || omega == 0 || eta_dot == 0) {
        return;
    }
    model_eta_dot_from_rates(eta, omega, result);
    copy(3, result, eta_dot);
}
