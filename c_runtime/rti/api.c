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

/* The layout fits the public, opaque block (nmpc_controller.h checks that: the block is a
   union of unsigned char[<NAME>_WORKSPACE_BYTES] with a real and an int, and the layout's
   members are reals and ints only), and the QP runtime's workspace fits its storage. */
NMPC_CHECK(sizeof(solver_state) <= sizeof(((workspace *)0)->solver_storage),
           solver_storage_is_large_enough);
NMPC_CHECK(sizeof(real) == sizeof(nmpc_rt_real), one_real_type);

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
    return status != 0 ? status : check_arguments(x, eta_d, u);
}

/* Bad input: u = 0 (when it can be written), *info says why, the workspace is unchanged. */
static int refuse(int status, real u[NU], info_t *info)
{
    static const info_t nothing_done = {0}; /* no subproblem: every count, slack and d_hat 0 */
    if (u != 0) {
        fill(NU, LIT(0.0), u);
    }
    if (info != 0) {
        *info = nothing_done;
        info->status = status;
        info->cost = (real)NAN;
        info->terminal_ratio = (real)NAN;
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
    ws->resume = 0;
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
#ifdef NMPC_RTI_LAG
    fill(NU, LIT(0.0), ws->applied_torque); /* the motors at rest */
    fill(NU * NU, LIT(0.0), ws->terminal_map);
#endif
    /* The QP storage's constant entries: the rows' structural zeros (condense), the bounds,
       and the slack's row and column of the soft subproblem (soft_subproblem). */
    fill(SOFT_ROWS * SOFT_NZ, LIT(0.0), &ws->qp_A[0][0]);
    fill(NZ, LIT(-1.0), ws->lb);
    fill(NZ, LIT(1.0), ws->ub);
    ws->lb[NZ] = LIT(0.0);
    ws->ub[NZ] = NMPC_RT_QP_INF;
#ifndef NMPC_RTI_LAG /* with the lag: qp_H_w below (no H in z) */
    fill(SOFT_NZ, LIT(0.0), ws->qp_H[NZ]);
    ws->qp_H[NZ][NZ] = NMPC_CONFIG(SLACK_HESSIAN);
#endif
    ws->qp_g[NZ] = NMPC_CONFIG(STATE_PENALTY);
    /* The slack's weight in the state rows of stage k = 1..N of the least-violation
       subproblem (subproblem.soft_qcqp): state_slack_decay^(k-1), all 1 by default. */
    for (i = 0; i < NROWS; ++i) {
        ws->qp_A[2 * i][NZ] = -DATA.state_slack_weights[i / ROWS_PER_STAGE];
        ws->qp_A[2 * i + 1][NZ] = DATA.state_slack_weights[i / ROWS_PER_STAGE];
    }
    for (i = 0; i < NELLIPSOID; ++i) {
        ws->Lq[i][NZ] = LIT(0.0);
    }
#ifdef NMPC_RTI_LAG /* the same in the basis of the applied torques (T leaves the slack) */
    fill(SOFT_NZ, LIT(0.0), ws->qp_H_w[NZ]);
    ws->qp_H_w[NZ][NZ] = NMPC_CONFIG(SLACK_HESSIAN);
    for (i = 0; i < NELLIPSOID; ++i) {
        ws->Lq_w[i][NZ] = LIT(0.0);
    }
#endif
    ws->initialized = INITIALIZED;
    return 0;
}

int NMPC_API(prepare)(NMPC_API(workspace) *public_ws)
{
    workspace *ws = layout_of(public_ws);
    real x_pred[NXP];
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
    ws->has_linearization = 1;
    if (ws->resume) { /* the linearization stays for the resumed QP (ladder.c) */
        NMPC_RT(rti_shift_plan)(ws, ws->plan, x_pred, ws->previous_eta_d);
        return 0;
    }
    for (k = 0; k + 1 < N; ++k) { /* plan <- plan[1:], u_CTC appended by linearize */
        copy(NU, ws->plan + NU * (k + 1), ws->plan + NU * k);
    }
    NMPC_RT(rti_linearize)(ws, x_pred, N - 1, ws->previous_eta_d);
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
#ifdef NMPC_RTI_LAG
    real applied[NU]; /* the applied torque's estimate at this measurement */
    real acted[NU] = {0}; /* the torque that acts over the coming sample */
    int i;
#endif
    if (status != 0) {
        return refuse(status, u, info);
    }
#ifdef NMPC_RTI_LAG
    if (NMPC_CONFIG(INPUT_DELAY_STEPS) && ws->has_previous) {
        copy(NU, ws->previous_u, acted); /* the torque in flight */
    }
#endif
    copy(NX, x, ws->previous_x);
    copy(3, eta_d, ws->previous_eta_d);
    ws->previous_eta_d[2] = nearest_heading(eta_d[2], ws->previous_x[2]); /* the short way */
#ifdef NMPC_RTI_DISTURBANCE
    NMPC_RT(rti_observe)(ws, ws->previous_x);
#endif
#ifdef NMPC_RTI_LAG
    {
        /* The prediction state [x, tau_hat] (tau_hat + d_hat with a [disturbance] table:
           the state's torque is the net one). */
        real v[NU];
        copy(NU, ws->applied_torque, applied);
        copy(NU, net_torque(ws, applied, v), ws->previous_x + NX);
    }
#endif
#if NMPC_CONFIG(INPUT_DELAY_STEPS)
    {
        /* The torque computed now takes effect one sample later: plan from the state then,
           predicted with the torque in flight (zero before the first one). */
        real in_flight[NU] = {0};
        real x_then[NXP];
        if (ws->has_previous) {
            copy(NU, ws->previous_u, in_flight);
        }
        predict(ws, ws->previous_x, in_flight, x_then);
        copy(NXP, x_then, ws->previous_x);
#ifdef NMPC_RTI_DISTURBANCE
        copy(NU, in_flight, ws->acted_u); /* what acts over the coming sample */
#endif
    }
#endif
    result = NMPC_RT(rti_feedback)(ws, ws->previous_x, ws->previous_eta_d, u, info);
#if defined(NMPC_RTI_DISTURBANCE) && !NMPC_CONFIG(INPUT_DELAY_STEPS)
    copy(NU, ws->previous_u, ws->acted_u); /* the torque applied now acts over the sample */
#endif
#ifdef NMPC_RTI_LAG
    {
        /* tau_hat <- a tau_hat + (1 - a) u_acted: the exact lag over the coming sample, with
           the torque that acts over it (the one in flight with the input delay). */
        if (!NMPC_CONFIG(INPUT_DELAY_STEPS)) {
            copy(NU, ws->previous_u, acted);
        }
        for (i = 0; i < NU; ++i) {
            ws->applied_torque[i] = DATA.lag_factor[i] * applied[i] +
                                    (LIT(1.0) - DATA.lag_factor[i]) * acted[i];
        }
        if (info != 0) {
            copy(NU, applied, info->applied_torque);
        }
    }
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

const char *NMPC_API(status_message)(int status)
{
    return status_message(status);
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
