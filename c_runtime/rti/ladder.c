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
        plan[k] = ws->z_bar[k] * DATA.u_max[k % NU];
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

/* The figures of one feedback, as the phases of rti_feedback find them (reported in info). */
typedef struct {
    const real *applied; /* the plan whose first torque is applied; 0 until a rung gives one */
    real eps, state_slack, terminal_slack;
    int status, qp_status, qp_iterations, multiplier_steps, work;
    int solved; /* a subproblem's plan is in ws->plan */
    int cost_decrease_failed;
} feedback_figures;

/* What the last reported check of a plan found (rti_check_plan writes them; apart from the
   feedback's figures, whose address then never leaves rti_feedback and its phases). */
typedef struct {
    real terminal_ratio, cost;
    int within_state_limits;
} check_figures;

/* The linearization this sample's first subproblem is solved on: the one prepare made, or
   when there is none the saturated CTC law rolled out from x, or when the stopped QP to
   resume was for another set point the plan (shifted by prepare) from x, charged
   WORK_LINEARIZATION. Returns the work charged. */
static int sample_linearization(workspace *ws, const real x[NXP], const real eta_d[3])
{
    int work = 0;
    if (!ws->has_linearization) {
        ws->active_size = 0;
        ws->lam = LIT(0.0);
        ws->resume = 0;
        NMPC_RT(rti_linearize)(ws, x, 0, eta_d);
    } else if (ws->resume && !same_set_point(eta_d, ws->resume_eta_d)) {
        ws->resume = 0;
        work = NMPC_CONFIG(WORK_LINEARIZATION);
        NMPC_RT(rti_linearize)(ws, x, N, eta_d);
    }
    ws->has_linearization = 0; /* used by this sample */
    ws->trace_count = 0;
    return work;
}

/* The relaxation levels of one subproblem, state limits first: from start_level, the
   terminal set relaxed alone, then the state rows too, each solve with what is left of the
   step's budget, until one gives a plan (or STATE_SOFT was tried). Returns the last level. */
static int solve_levels(workspace *ws, feedback_figures *f, const real eta_d[3])
{
    const NMPC_RT(qcqp_result) *result = &solver(ws)->result;
    int level = ws->start_level;
    for (;;) {
        /* After a failed hard search, the relaxed one takes no multiplier step. */
        const int relaxed_after_hard = level == TERMINAL_SOFT && ws->start_level == HARD;
        f->qp_status = NMPC_RT(rti_solve_subproblem)(
            ws, level, NMPC_CONFIG(QP_MAX_ITERATIONS) - f->qp_iterations,
            relaxed_after_hard ? 0 : NMPC_CONFIG(MULTIPLIER_STEPS) - f->multiplier_steps,
            NMPC_CONFIG(MAX_WORK) - f->work, ws->resume);
        /* Only the step's first solve resumes (STATE_SOFT never does), and a solve that
           worked leaves its own factors in the solver (keep_iterate may set it again). */
        if (level != STATE_SOFT || result->work > 0) {
            ws->resume = 0;
        }
        f->qp_iterations += result->iterations;
        f->multiplier_steps += result->multiplier_steps;
        f->work += result->work;
        if (level == STATE_SOFT || has_solution(f->qp_status)) {
            return level;
        }
        if (level == TERMINAL_SOFT && !f->solved) {
            keep_iterate(ws, result, eta_d);
        }
        level += 1;
    }
}

static void trace_subproblem(workspace *ws, int j, int qp_status, int level)
{
    const NMPC_RT(qcqp_result) *result = &solver(ws)->result;
    ws->trace_qp_status[j] = qp_status;
    ws->trace_iterations[j] = result->iterations;
    ws->trace_multiplier_steps[j] = result->multiplier_steps;
    ws->trace_lam[j] = result->lam;
    ws->trace_certified[j] = -1;
    ws->trace_soft[j] = level;
    ws->trace_terminal_ratio[j] = (real)NAN;
    ws->trace_count = j + 1;
}

/* A solved subproblem at a level: its slacks, the level the next one starts at (RTI
   continuation: while the terminal set stays out of reach, the next subproblem starts
   relaxed; it still returns the hard solution when one exists with an ellipsoid multiplier
   below the cap), and its plan becomes ws->plan. */
static void accept_subproblem(workspace *ws, feedback_figures *f, int level)
{
    const NMPC_RT(qcqp_result) *result = &solver(ws)->result;
    if (level == STATE_SOFT) {
        f->state_slack = result->qp.z[NZ];
    }
    if (level != HARD) {
        f->terminal_slack = result->h > LIT(0.0) ? result->h : LIT(0.0);
    }
    ws->start_level = level != HARD && result->h > LIT(0.0) ? TERMINAL_SOFT : HARD;
    NMPC_RT(rti_accept_solution)(ws, level);
    f->solved = 1;
}

/* ws->plan rolled through the nonlinear model and tested (12b)-(12c): certified, it is
   applied (rung 0), its cost compared with the shifted last certified plan's, and kept as
   the certified plan. Returns whether it was certified. */
static int certify_plan(workspace *ws, feedback_figures *f, check_figures *check, int j,
                        const real x[NXP], const real x_e[NXP], const real eta_d[3])
{
    ws->trace_certified[j] = NMPC_RT(rti_check_plan)(ws, ws->plan, x, x_e, f->eps,
                                                     &check->terminal_ratio, &check->cost,
                                                     &check->within_state_limits);
    ws->trace_terminal_ratio[j] = check->terminal_ratio;
    if (!ws->trace_certified[j]) {
        return 0;
    }
    f->applied = ws->plan;
    f->status = NMPC_CONFIG(STATUS_CERTIFIED);
    if (NMPC_RT(rti_certified_for)(ws, eta_d)) {
        f->cost_decrease_failed = check->cost > NMPC_RT(rti_candidate_cost)(ws, x, x_e, eta_d);
    }
    copy(NZ, ws->plan, ws->certified_plan);
    copy(3, eta_d, ws->certified_eta_d);
    ws->has_certified = 1;
    return 1;
}

/* State limits first: the least-violation plan is the linearized model's; when its rollout
   leaves the limits and the rollout of the plan this subproblem was linearized along keeps
   them, that plan stays. The check of ws->plan stays the one reported (within_state_limits
   is not read after a STATE_SOFT level). */
static void keep_limits_after_state_soft(workspace *ws, const feedback_figures *f,
                                         const real x[NXP], const real x_e[NXP])
{
    int within_state_limits = 0;
    linearization_plan(ws, ws->candidate);
    (void)NMPC_RT(rti_check_plan)(ws, ws->candidate, x, x_e, f->eps, 0, 0,
                                  &within_state_limits);
    if (within_state_limits) {
        copy(NZ, ws->candidate, ws->plan);
    }
}

/* The subproblems: relinearized along the last plan while it is not certified, at most
   MAX_LINEARIZATIONS and within the work budget; they stop at a subproblem without a
   solution, and after a relaxed one unless its rollout leaves the state limits
   (TERMINAL_SOFT only: relinearizing does not make an infeasible subproblem feasible, it
   only corrects a relaxed plan whose nonlinear rollout leaves the state limits). */
static void solve_subproblems(workspace *ws, feedback_figures *f, check_figures *check,
                              const real x[NXP], const real x_e[NXP], const real eta_d[3])
{
    int j;
    for (j = 0; j < NMPC_CONFIG(MAX_LINEARIZATIONS); ++j) {
        int level;
        if (j > 0) {
            if (f->work + NMPC_CONFIG(WORK_LINEARIZATION) > NMPC_CONFIG(MAX_WORK)) {
                return; /* the work budget does not cover another subproblem */
            }
            f->work += NMPC_CONFIG(WORK_LINEARIZATION);
            NMPC_RT(rti_linearize)(ws, x, N, eta_d);
        }
        NMPC_RT(rti_feedback_qp)(ws, x, x_e, f->eps, ws->resume);
        level = solve_levels(ws, f, eta_d);
        trace_subproblem(ws, j, f->qp_status, level);
        if (!has_solution(f->qp_status)) {
            return;
        }
        accept_subproblem(ws, f, level);
        if (certify_plan(ws, f, check, j, x, x_e, eta_d)) {
            return;
        }
        if (level == STATE_SOFT && !check->within_state_limits) {
            keep_limits_after_state_soft(ws, f, x, x_e);
        }
        if (level == STATE_SOFT || (level == TERMINAL_SOFT && check->within_state_limits)) {
            return;
        }
    }
}

/* The rungs below a certified plan: the last certified plan shifted, only while x keeps the
   state limits its rollout was certified with and its rollout from x still passes the check
   (rung 1: a vehicle off the plan's prediction, by a torque or a lag the model does not
   have, is evidence that its certificate no longer holds, docs/method.md §12.6); the last
   subproblem's plan,
   uncertified (rung 2); when none was solved within the budget (§8.11), the plan this
   sample was linearized along (the last plan, shifted) while its rollout from x keeps the
   limits (rung 2; its check is not reported: info keeps NaN, as python-rti's), else the
   fallback law (rung 3). */
static void fall_back(workspace *ws, feedback_figures *f, check_figures *check,
                      const real x[NXP], const real x_e[NXP], const real eta_d[3])
{
    if (NMPC_RT(rti_certified_for)(ws, eta_d) && NMPC_RT(rti_within_state_limits)(x)) {
        int keeps_limits;
        NMPC_RT(rti_shift_plan)(ws, ws->certified_plan, x, eta_d);
        if (NMPC_RT(rti_check_plan)(ws, ws->certified_plan, x, x_e, f->eps, 0, 0,
                                    &keeps_limits)) {
            f->applied = ws->certified_plan;
            f->status = NMPC_CONFIG(STATUS_FALLBACK_SHIFTED);
            return;
        }
    }
    ws->has_certified = 0;
    if (!f->solved) {
        (void)NMPC_RT(rti_check_plan)(ws, ws->plan, x, x_e, f->eps, &check->terminal_ratio,
                                      &check->cost, &check->within_state_limits);
        check->terminal_ratio = (real)NAN;
        check->cost = (real)NAN;
    }
    if (f->solved || check->within_state_limits) {
        f->applied = ws->plan;
        f->status = NMPC_CONFIG(STATUS_FALLBACK_UNCERTIFIED);
    } else {
        /* (into the scratch plan: the frame of rti_feedback is on the stack bound's deepest
           chain) */
        NMPC_RT(rti_fallback_law)(ws, x, eta_d, ws->candidate);
        f->applied = ws->candidate;
        f->status = NMPC_CONFIG(STATUS_FALLBACK_LAW);
    }
}

static void report(const workspace *ws, const feedback_figures *f, const check_figures *check,
                   info_t *info)
{
    info->status = f->status;
    info->qp_solves = ws->trace_count;
    info->qp_iterations = f->qp_iterations;
    info->multiplier_steps = f->multiplier_steps;
    info->work = f->work;
    info->qp_status = f->qp_status;
    info->eps = f->eps;
    info->cost = check->cost;
    info->lam = ws->trace_lam[ws->trace_count - 1];
    info->terminal_ratio = check->terminal_ratio;
    info->state_slack = f->state_slack;
    info->terminal_slack = f->terminal_slack;
    info->cost_decrease_failed = f->cost_decrease_failed;
#ifdef NMPC_RTI_DISTURBANCE
    copy(NU, ws->disturbance, info->disturbance);
    info->disturbance_reset = ws->disturbance_reset;
#endif
}

int NMPC_RT(rti_feedback)(workspace *ws, const real x[NXP], const real eta_d[3], real u[NU],
                           info_t *info)
{
    feedback_figures f;
    check_figures check;
    real x_e[NXP];
    int i;
    for (i = 0; i < NXP; ++i) {
        x_e[i] = i < 3 ? eta_d[i] : LIT(0.0);
    }
    f.applied = 0;
    f.eps = terminal_radius(eta_d);
    check.terminal_ratio = (real)NAN;
    check.cost = (real)NAN;
    check.within_state_limits = 0;
    f.state_slack = LIT(0.0);
    f.terminal_slack = LIT(0.0);
    f.status = NMPC_CONFIG(STATUS_FALLBACK_LAW);
    f.qp_status = 0;
    f.qp_iterations = 0;
    f.multiplier_steps = 0;
    f.solved = 0;
    f.cost_decrease_failed = 0;
    f.work = sample_linearization(ws, x, eta_d);
    solve_subproblems(ws, &f, &check, x, x_e, eta_d);
    if (f.applied == 0) {
        fall_back(ws, &f, &check, x, x_e, eta_d);
    }
    for (i = 0; i < NU; ++i) {
        u[i] = saturate(f.applied[i], DATA.u_max[i]);
    }
    copy(NU, u, ws->previous_u);
    ws->has_previous = 1;
    /* RTI continuation: when none was solved, ws->plan stays this sample's linearization
       point, which the next sample shifts and solves again from the kept iterate. */
    ws->has_plan = 1;
    if (info != 0) {
        report(ws, &f, &check, info);
    }
    return f.status;
}
