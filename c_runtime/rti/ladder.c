/*
 * ladder.c: the feedback after the checks of the input (python_rti.py's feedback): the
 * subproblems and the fallback ladder's rungs; see rti.h. The QP with the exact terminal
 * ellipsoid, warm-started; the plan rolled through the nonlinear model and tested; while it
 * is not certified, a relinearization along the new plan from the measured state and
 * another subproblem (at most MAX_LINEARIZATIONS); when a subproblem has no solution (the OCP
 * is infeasible), the terminal set is relaxed with the state rows kept (TERMINAL_SOFT), and
 * only when the state rows cannot be met either, they are relaxed too (STATE_SOFT, the
 * least-violation plan, warm-started where the relaxed search stopped; when its rollout
 * leaves the state limits and that of the plan the subproblem was linearized along keeps
 * them, the latter stays). The relinearization stops after a relaxed plan unless its rollout
 * leaves the state limits (TERMINAL_SOFT only). Then the rungs: the certified plan, the last
 * certified plan shifted (same set point, x within the state limits), the last subproblem's
 * plan uncertified; when no subproblem was solved within the step's budget, the plan this
 * sample was linearized along while its rollout keeps the state limits, else the fallback
 * law (fallback_law.c), and the next sample continues from where the relaxed QP stopped
 * (keep_iterate). The applied torque is clipped: |u_i| <= u_max_i always.
 */
#include "rti.h"

static const real u_max[NU] = NMPC_CONFIG(U_MAX);

NOINLINE void NMPC_RT(rti_shift_plan)(const workspace *ws, real plan[NZ], const real x0[NXP],
                                      const real eta_d[3])
{
    real x[NXP], x_next[NXP];
    int k;
    copy(NXP, x0, x);
    for (k = 1; k < N; ++k) {
        predict(ws, x, plan + NU * k, x_next);
        copy(NXP, x_next, x);
    }
    for (k = 0; k + 1 < N; ++k) {
        copy(NU, plan + NU * (k + 1), plan + NU * k);
    }
    saturated_ctc(ws, x, eta_d, plan + NU * (N - 1));
}

/* The plan this sample's subproblem was linearized along: z_bar scaled back to torques. */
static void linearization_plan(const workspace *ws, real plan[NZ])
{
    int k;
    for (k = 0; k < NZ; ++k) {
        plan[k] = ws->z_bar[k] * u_max[k % NU];
    }
}

/* eps of (33): min(eps_max, phi_max - max(|phi_d|, |theta_d|), omega_max / sqrt(1 + s^2)). */
static real terminal_radius(const real eta_d[3])
{
    const real phi_d = ABS(eta_d[0]);
    const real theta_d = ABS(eta_d[1]);
    const real room = NMPC_CONFIG(ANGLE_MAX) - (phi_d > theta_d ? phi_d : theta_d);
    real eps = NMPC_CONFIG(EPS_MAX);
    if (room < eps) {
        eps = room;
    }
    if (NMPC_CONFIG(EPS_RATE_BOUND) < eps) {
        eps = NMPC_CONFIG(EPS_RATE_BOUND);
    }
    return eps;
}

/* The applied torque: clipped, and 0 for NaN (only a state far outside the model's domain,
   where W (3) is singular, gives one: e.g. theta at +-90 deg). */
static real saturate(real v, real bound)
{
    return v == v ? clip(v, bound) : LIT(0.0);
}

static int same_set_point(const real a[3], const real b[3])
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/* A QCQP status that gives a plan (a hard QCQP never returns PENALIZED). */
static int has_solution(int qp_status)
{
    return qp_status == NMPC_RT_QP_SOLVED || qp_status == NMPC_RT_QCQP_INEXACT ||
           qp_status == NMPC_RT_QCQP_PENALIZED;
}

/* RTI continuation of a step that solved no subproblem: when this one's TERMINAL_SOFT
   search was cut short by its budget (MAX_ITERATIONS), the next sample's relaxed solve starts
   from the working set and multiplier where it stopped (the active-set iteration goes on,
   with a fresh budget, instead of restarting). A search that ended INFEASIBLE is not
   continued: on an infeasible QP the dual method's multipliers grow without bound along the
   dual's ray (by 1e17 within 9 iterations on `jumps`), so its iterate is no warm start. Nor
   is one with a multiplier beyond KEPT_MULTIPLIER_MAX, a stop on the way along such a ray.
   When its QP stopped on its iteration limit, the next sample resumes that QP itself on this
   linearization (ws->resume), unless a later solve of this step overwrites the solver's
   factors. */
static void keep_iterate(workspace *ws, const NMPC_RT(qcqp_result) *result, const real eta_d[3])
{
    int k;
    ws->start_level = TERMINAL_SOFT;
    if (result->status != NMPC_RT_QP_MAX_ITERATIONS) {
        return;
    }
    for (k = 0; k < NROWS + NZ; ++k) {
        const real y = k < NROWS ? result->qp.y_rows[k] : result->qp.y_bounds[k - NROWS];
        if (!(ABS(y) < NMPC_CONFIG(KEPT_MULTIPLIER_MAX))) {
            return;
        }
    }
    ws->active_size = result->qp.active.size;
    for (k = 0; k < result->qp.active.size; ++k) {
        ws->active_constraint[k] = result->qp.active.constraint[k];
        ws->active_side[k] = result->qp.active.side[k];
    }
    ws->lam = result->lam;
    ws->resume = result->resumable;
    copy(3, eta_d, ws->resume_eta_d);
}

int NMPC_RT(rti_feedback)(workspace *ws, const real x[NXP], const real eta_d[3], real u[NU],
                           info_t *info)
{
    real x_e[NXP];
    const real *applied = 0;
    real eps, terminal_ratio = (real)NAN, cost = (real)NAN;
    real state_slack = LIT(0.0), terminal_slack = LIT(0.0);
    int status, qp_status = 0, qp_iterations = 0, multiplier_steps = 0, work = 0, solved = 0;
    int cost_decrease_failed = 0, within_state_limits = 0;
    int j, i;
    for (i = 0; i < NXP; ++i) {
        x_e[i] = i < 3 ? eta_d[i] : LIT(0.0);
    }
    eps = terminal_radius(eta_d);
    if (!ws->has_linearization) {
        ws->active_size = 0;
        ws->lam = LIT(0.0);
        ws->resume = 0;
        NMPC_RT(rti_linearize)(ws, x, 0, eta_d); /* the saturated CTC law rolled out from x */
    } else if (ws->resume && !same_set_point(eta_d, ws->resume_eta_d)) {
        /* The set point changed: the stopped QP is not this sample's; linearize along the
           plan (shifted by prepare) from x. */
        ws->resume = 0;
        work = NMPC_CONFIG(WORK_LINEARIZATION);
        NMPC_RT(rti_linearize)(ws, x, N, eta_d);
    }
    ws->has_linearization = 0; /* used by this sample */
    ws->trace_count = 0;
    status = NMPC_CONFIG(STATUS_FALLBACK_LAW);
    /* The subproblems: relinearized along the last plan while it is not certified. */
    for (j = 0; j < NMPC_CONFIG(MAX_LINEARIZATIONS); ++j) {
        const NMPC_RT(qcqp_result) *result = &solver(ws)->result;
        int level = ws->start_level;
        if (j > 0) {
            if (work + NMPC_CONFIG(WORK_LINEARIZATION) > NMPC_CONFIG(MAX_WORK)) {
                break; /* the work budget does not cover another subproblem */
            }
            work += NMPC_CONFIG(WORK_LINEARIZATION);
            NMPC_RT(rti_linearize)(ws, x, N, eta_d);
        }
        NMPC_RT(rti_feedback_qp)(ws, x, x_e, eps, ws->resume);
        /* State limits first: the terminal set relaxed alone, then the state rows too; each
           solve with what is left of the step's budget. */
        for (;;) {
            /* After a failed hard search, the relaxed one takes no multiplier step. */
            const int relaxed_after_hard = level == TERMINAL_SOFT && ws->start_level == HARD;
            qp_status = NMPC_RT(rti_solve_subproblem)(
                ws, level, NMPC_CONFIG(QP_MAX_ITERATIONS) - qp_iterations,
                relaxed_after_hard ? 0 : NMPC_CONFIG(MULTIPLIER_STEPS) - multiplier_steps,
                NMPC_CONFIG(MAX_WORK) - work, ws->resume);
            /* Only the step's first solve resumes (STATE_SOFT never does), and a solve that
               worked leaves its own factors in the solver (keep_iterate may set it again). */
            if (level != STATE_SOFT || result->work > 0) {
                ws->resume = 0;
            }
            qp_iterations += result->iterations;
            multiplier_steps += result->multiplier_steps;
            work += result->work;
            if (level == STATE_SOFT || has_solution(qp_status)) {
                break;
            }
            if (level == TERMINAL_SOFT && !solved) {
                keep_iterate(ws, result, eta_d);
            }
            level += 1;
        }
        ws->trace_qp_status[j] = qp_status;
        ws->trace_iterations[j] = result->iterations;
        ws->trace_multiplier_steps[j] = result->multiplier_steps;
        ws->trace_lam[j] = result->lam;
        ws->trace_certified[j] = -1;
        ws->trace_soft[j] = level;
        ws->trace_terminal_ratio[j] = (real)NAN;
        ws->trace_count = j + 1;
        if (!has_solution(qp_status)) {
            break;
        }
        if (level == STATE_SOFT) {
            state_slack = result->qp.z[NZ];
        }
        if (level != HARD) {
            terminal_slack = result->h > LIT(0.0) ? result->h : LIT(0.0);
        }
        /* RTI continuation: while the terminal set stays out of reach, the next subproblem
           starts relaxed (it still returns the hard solution when one exists with an
           ellipsoid multiplier below the cap). */
        ws->start_level = level != HARD && result->h > LIT(0.0) ? TERMINAL_SOFT : HARD;
        NMPC_RT(rti_accept_solution)(ws, level);
        solved = 1;
        ws->trace_certified[j] = NMPC_RT(rti_check_plan)(ws, ws->plan, x, x_e, eps,
                                                         &terminal_ratio, &cost,
                                                         &within_state_limits);
        ws->trace_terminal_ratio[j] = terminal_ratio;
        if (ws->trace_certified[j]) {
            applied = ws->plan;
            status = NMPC_CONFIG(STATUS_CERTIFIED);
            if (NMPC_RT(rti_certified_for)(ws, eta_d)) {
                cost_decrease_failed = cost > NMPC_RT(rti_candidate_cost)(ws, x, x_e, eta_d);
            }
            copy(NZ, ws->plan, ws->certified_plan);
            copy(3, eta_d, ws->certified_eta_d);
            ws->has_certified = 1;
            break;
        }
        if (level == STATE_SOFT && !within_state_limits) {
            /* State limits first: the least-violation plan is the linearized model's; when
               its rollout leaves the limits and the rollout of the plan this subproblem was
               linearized along keeps them, that plan stays. The check of ws->plan stays the
               one reported (within_state_limits is not read after a STATE_SOFT level). */
            linearization_plan(ws, ws->candidate);
            (void)NMPC_RT(rti_check_plan)(ws, ws->candidate, x, x_e, eps, 0, 0,
                                          &within_state_limits);
            if (within_state_limits) {
                copy(NZ, ws->candidate, ws->plan);
            }
        }
        if (level == STATE_SOFT || (level == TERMINAL_SOFT && within_state_limits)) {
            /* Relinearizing does not make an infeasible subproblem feasible; it only corrects
               a relaxed plan whose nonlinear rollout leaves the state limits. */
            break;
        }
    }
    /* The rungs below a certified plan. The shifted plan only while x keeps the state limits
       its rollout was certified with, and its rollout from x still passes the check: a
       vehicle off the plan's prediction (a torque or a lag the model does not have) is
       evidence that its certificate no longer holds (docs/method.md §12.6). */
    if (applied == 0) {
        int shifted_certified = 0;
        if (NMPC_RT(rti_certified_for)(ws, eta_d) && NMPC_RT(rti_within_state_limits)(x)) {
            int keeps_limits;
            NMPC_RT(rti_shift_plan)(ws, ws->certified_plan, x, eta_d);
            shifted_certified = NMPC_RT(rti_check_plan)(ws, ws->certified_plan, x, x_e, eps,
                                                        0, 0, &keeps_limits);
        }
        if (shifted_certified) {
            applied = ws->certified_plan;
            status = NMPC_CONFIG(STATUS_FALLBACK_SHIFTED);
        } else {
            ws->has_certified = 0;
            if (!solved) {
                /* None solved within the budget (§8.11): the plan this sample was linearized
                   along (the last plan, shifted) while its rollout from x keeps the limits.
                   Its check is not reported: info keeps NaN, as python-rti's. */
                (void)NMPC_RT(rti_check_plan)(ws, ws->plan, x, x_e, eps, &terminal_ratio,
                                              &cost, &within_state_limits);
                terminal_ratio = (real)NAN;
                cost = (real)NAN;
            }
            if (solved || within_state_limits) {
                applied = ws->plan;
                status = NMPC_CONFIG(STATUS_FALLBACK_UNCERTIFIED);
            } else {
                /* (into the scratch plan: the frame of this function is on the stack bound's
                   deepest chain) */
                NMPC_RT(rti_fallback_law)(ws, x, eta_d, ws->candidate);
                applied = ws->candidate;
                status = NMPC_CONFIG(STATUS_FALLBACK_LAW);
            }
        }
    }
    for (i = 0; i < NU; ++i) {
        u[i] = saturate(applied[i], u_max[i]);
    }
    copy(NU, u, ws->previous_u);
    ws->has_previous = 1;
    /* RTI continuation: when none was solved, ws->plan stays this sample's linearization
       point, which the next sample shifts and solves again from the kept iterate. */
    ws->has_plan = 1;
    if (info != 0) {
        info->status = status;
        info->qp_solves = ws->trace_count;
        info->qp_iterations = qp_iterations;
        info->multiplier_steps = multiplier_steps;
        info->work = work;
        info->qp_status = qp_status;
        info->eps = eps;
        info->cost = cost;
        info->lam = ws->trace_lam[ws->trace_count - 1];
        info->terminal_ratio = terminal_ratio;
        info->state_slack = state_slack;
        info->terminal_slack = terminal_slack;
        info->cost_decrease_failed = cost_decrease_failed;
#ifdef NMPC_RTI_DISTURBANCE
        copy(NU, ws->disturbance, info->disturbance);
        info->disturbance_reset = ws->disturbance_reset;
#endif
    }
    return status;
}
