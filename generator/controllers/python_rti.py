"""python-rti: SQP real-time iteration in numpy, the algorithm the generated C implements.

One sample (prepare + feedback, see problem/subproblem.py for the subproblem):
1. prepare (before the measurement arrives): shift the previous plan by one sample, append
   u_CTC (for the previous set point) at its end, and linearize it along its rollout from the
   predicted state (the previous state and input through RK4);
2. feedback: eps from (33); the QP with the exact terminal ellipsoid (qp.solve_qcqp),
   warm-started from the previous active set; roll the new plan through the nonlinear
   model and check (12b)-(12c) (plan_check.py); while it is not certified, relinearize along
   the new plan from the measured state and solve again, at most rti.max_linearizations
   subproblems in all;
   When a subproblem has no solution (the OCP is infeasible, docs/method.md §6 item 9), the
   terminal set is relaxed first, the state rows kept (TERMINAL_SOFT); only when the state
   rows cannot be met either, their exact-penalty version (subproblem.soft_qcqp, STATE_SOFT),
   warm-started where the relaxed search stopped and at the multiplier's cap, gives the
   least-violation plan; when its rollout leaves the state limits and that of the plan the
   subproblem was linearized along keeps them, the latter stays; the relinearization stops
   there;
3. the fallback ladder (statuses.py): a certified plan (status 0); else the previous
   certified plan, shifted, with u_CTC appended, while the set point is unchanged (status 1);
   else the last subproblem's plan, uncertified (status 2). When no subproblem was solved
   within the step's budget: the plan the step was linearized along (the last plan, shifted)
   while its rollout keeps the angle and rate limits (status 2), else the fallback law that
   keeps them (reference/fallback_law.py, status 3); the next sample continues the relaxed
   QP from where it stopped (docs/method.md §8.11). The torque is clipped to |u| <= u_max.

With a [disturbance] table (offset-free MPC), each feedback first updates the estimate d_hat
of the disturbance torque (observer.observe, from the measured state and the torque that acted
over the last sample); the prediction sees u + d_hat with d_hat held over the horizon, the
stage cost weighs u + d_hat, the terminal law is u_CTC(x) - d_hat (saturated), the fallback
law's torque is less d_hat too, and |u| <= u_max stays on the applied torque. Without the
table none of this runs.

With an [actuator] table the prediction state is [eta, eta_dot, tau] (model.py): the applied
torque tau is not measured, and the controller carries its estimate forward from its own
commands through the exact lag, tau_hat <- a tau_hat + (1 - a) u_acted, a = exp(-delta / T)
(u_acted: the torque that acted over the sample, the one in flight with the input delay);
it starts at zero (the motors at rest) and is reported as details["applied_torque"]. The
terminal law is the lag's (model.lag_terminal_law), the QP's terminal set and weight those of
the set point linearized for (subproblem.linearize), and the fallback law acts on the rigid
body's state.

A certified plan's cost (11) is also compared with that of the shifted previous certified
plan, the candidate of the suboptimal-MPC stability argument; a higher cost is reported
(details["cost_decrease_failed"]), not corrected.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from attitude_nmpc.problem import work_budget
from attitude_nmpc.reference import qp
from attitude_nmpc import statuses
from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import Design, design as run_design
from attitude_nmpc.design.estimator import with_estimator
from attitude_nmpc.reference.fallback_law import FallbackLaw
from attitude_nmpc.problem.model import NU, Model, as_array, build_model
from attitude_nmpc.reference.observer import observe
from attitude_nmpc.problem.plan_check import PlanCheck, check_plan, rollout
from attitude_nmpc.problem.subproblem import (HARD, KEPT_MULTIPLIER_MAX, QCQP_TOLERANCE,
                                              STATE_SOFT, TERMINAL_SOFT, Linearization, QcqpData,
                                              SubproblemData, feedback_qp, linearize, net_torque,
                                              soft_qcqp, soft_working_set)
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers.heading import toward_heading
from attitude_nmpc.controllers.lag_qp import LagKernels
from attitude_nmpc.problem import lag_basis


@dataclass
class Subproblem:
    """One linearization and its QP solve, kept for comparison with the C code."""

    qcqp: QcqpData  # the problem of result
    result: qp.QCQPResult
    check: PlanCheck | None
    level: int  # HARD, TERMINAL_SOFT or STATE_SOFT: which constraints result relaxed
    failed: list[qp.QCQPResult]  # the failed solves at the levels before, in order

    def solves(self) -> list[qp.QCQPResult]:
        """Every QCQP solved for this linearization, in order."""
        return self.failed + [self.result]


@dataclass
class RtiTrace:
    """Every intermediate of one step."""

    eps: float
    subproblems: list[Subproblem] = field(default_factory=list)
    status: int = statuses.FALLBACK_LAW
    u: np.ndarray | None = None
    state_slack: float = 0.0  # the soft subproblem's slack s (units of the state bounds)
    terminal_slack: float = 0.0  # its terminal violation, ||Lq z + cq||^2 - 1 when > 0
    cost_decrease_failed: bool = False  # certified plan costlier than the shifted candidate
    work: int = 0  # the work units charged on the step's budget ([rti] max_work)
    resumed: bool = False  # the first solve resumed the last sample's stopped QP
    disturbance: np.ndarray | None = None  # the estimate d_hat used (None: no table)
    disturbance_reset: bool = False  # the estimate was not finite and was reset to zero
    applied_torque: np.ndarray | None = None  # the lag's estimate of tau used (None: no lag)


def _has_solution(result: qp.QCQPResult) -> bool:
    """A QCQP status that gives a plan (C: has_solution)."""
    return result.status in (qp.SOLVED, qp.INEXACT, qp.PENALIZED)


def _keeps_limits(check: PlanCheck) -> bool:
    """Does the plan's rollout keep the angle and rate limits (4)?"""
    return check.angle_ratio <= 1.0 and check.rate_ratio <= 1.0


@dataclass(frozen=True)
class Spent:
    """The step's budget used so far: active-set iterations, multiplier steps, work units."""

    iterations: int = 0
    multiplier_steps: int = 0
    work: int = 0

    def after(self, result: qp.QCQPResult) -> Spent:
        return Spent(self.iterations + result.iterations,
                     self.multiplier_steps + result.multiplier_steps, self.work + result.work)


class PythonRtiController:
    name = "python-rti"

    def __init__(self, config: Config, design: Design | None = None,
                 model: Model | None = None):
        self.config = config
        self.design = with_estimator(config, design or run_design(config), build_model)
        self.model = model or build_model(config, self.design)
        self.data = SubproblemData.from_design(config, self.design)
        if config.actuator is not None:  # the lag's QP formed as the C forms it (lag_qp.py),
            # its Hessian factored in the applied torques (lag_basis.py)
            self.data = replace(self.data, basis=lag_basis.for_controller(
                config, self.model, self.data))
            self.data = replace(self.data, lag_kernels=LagKernels.build(
                self.model, self.data, self.design.lag.inertia))
        # The step's work budget and the charge of a relinearization (C: MAX_WORK,
        # WORK_LINEARIZATION of <name>_internal.h; docs/method.md §8.11).
        self.max_work = work_budget.max_work(config)
        self.work_linearization = work_budget.linearization_work(
            config.controller.horizon_steps, work_budget.state_dimension(config))
        self.u_max = np.array(config.constraints.torque_max, dtype=float)
        self.fallback_law = FallbackLaw.from_design(config, self.design)
        self.lag_factor = (None if config.actuator is None else config.actuator.sample_factor(
            config.controller.sample_time))
        self.last_trace: RtiTrace | None = None
        self.reset()

    def reset(self) -> None:
        self.plan: np.ndarray | None = None  # last QP plan (N x 3), warm start
        self.active = qp.WorkingSet()
        self.lam = 0.0  # the terminal ellipsoid's multiplier of the last subproblem
        self.start_level = HARD  # the relaxation level the next subproblem starts at
        self.certified_plan: np.ndarray | None = None  # shifted each sample
        self.certified_eta_d: np.ndarray | None = None
        self.prev_x: np.ndarray | None = None
        self.prev_u: np.ndarray | None = None
        self.prev_eta_d: np.ndarray | None = None
        self.linearization: Linearization | None = None
        # A budget exit's stopped relaxed QP, which the next sample resumes on the same
        # linearization (C: ws->resume): (that linearization, its set point, the stopped
        # search's result), or None.
        self.resume: tuple[Linearization, np.ndarray, qp.QCQPResult] | None = None
        # The disturbance observer (a [disturbance] table only): the estimate, the state
        # measured at the last sample and the torque that acted over it.
        self.d_hat = None if self.design.estimator is None else np.zeros(NU)
        self.observed_x: np.ndarray | None = None
        self.observed_applied: np.ndarray | None = None  # the lag's estimate at that sample
        self.acted_u: np.ndarray | None = None
        # The applied torque's estimate (an [actuator] table only) at the next measurement.
        self.applied_torque = None if self.config.actuator is None else np.zeros(NU)

    # -- pieces -------------------------------------------------------------------------

    def saturated_ctc(self, x, eta_d) -> np.ndarray:
        """u_CTC(x) (- d_hat with the table), clipped to |u| <= u_max."""
        u = as_array(self.model.ctc(x, eta_d))
        if self.d_hat is not None:
            u = u - self.d_hat
        return np.clip(u, -self.u_max, self.u_max)

    def predict(self, x, u) -> np.ndarray:
        """RK4(x, u + d_hat): one sample of the prediction model."""
        return as_array(self.model.rk4(x, net_torque(u, self.d_hat)))

    def shifted(self, plan: np.ndarray, x0, eta_d) -> np.ndarray:
        """plan[1:], then u_CTC at the end of their rollout from x0 (the paper's candidate)."""
        head = plan[1:]
        x_end = rollout(self.model, x0, head, self.d_hat)[-1]
        return np.vstack([head, self.saturated_ctc(x_end, eta_d)])

    def initial_plan(self, x0, eta_d) -> np.ndarray:
        """The saturated CTC law rolled out from x0: the plan before any QP."""
        plan = np.zeros((self.data.N, NU))
        x = np.array(x0, dtype=float)
        for k in range(self.data.N):
            plan[k] = self.saturated_ctc(x, eta_d)
            x = self.predict(x, plan[k])
        return plan

    def certified_for(self, eta_d) -> bool:
        """Is there a certified plan (shifted every sample since) for this set point?"""
        return self.certified_plan is not None and np.array_equal(self.certified_eta_d, eta_d)

    def within_state_limits(self, x) -> bool:
        """Is x within the angle and rate limits (4)? C: rti_within_state_limits."""
        cons = self.config.constraints
        omega = as_array(self.model.body_rates(x))
        return bool(np.all(np.abs(x[:2]) <= cons.angle_max)
                    and np.all(np.abs(omega[:2]) <= cons.rate_max))

    def solve(self, sub: QcqpData, warm_start: qp.WorkingSet, lam_start: float,
              lam_max: float, spent: Spent = Spent(),
              resume: qp.QCQPResult | None = None) -> qp.QCQPResult:
        """The QCQP with what is left of the step's budget after the step's earlier solves
        (resume: the stopped search it continues, at self.lam)."""
        rti = self.config.rti
        return qp.solve_qcqp(
            qp.QPProblem(sub.H, sub.g, sub.A, sub.lbA, sub.ubA, sub.lb, sub.ub, sub.T, sub.H_w),
            sub.Lq, sub.cq, 1.0, warm_start=warm_start, lam_start=lam_start, lam_max=lam_max,
            max_iterations=rti.qp_max_iterations - spent.iterations,
            max_multiplier_steps=rti.multiplier_steps - spent.multiplier_steps,
            max_work=self.max_work - spent.work, tolerance=QCQP_TOLERANCE["double"],
            resume=resume, Lq_w=sub.Lq_w)

    # -- the two RTI phases --------------------------------------------------------------

    def prepare(self) -> None:
        """Linearize the shifted plan along its rollout from the predicted state. The QP's
        working set is kept unshifted: on saturated or limit-riding arcs the active pattern
        stays put in the horizon, and a shifted guess is dissolved constraint by constraint
        by the dual active-set method (docs/method.md §8.1)."""
        self.linearization = None
        if self.plan is None or self.prev_x is None:
            return
        x_pred = self.predict(self.prev_x, self.prev_u)
        self.plan = self.shifted(self.plan, x_pred, self.prev_eta_d)
        if self.resume is not None:
            self.linearization = self.resume[0]  # kept for the resumed QP
            return
        self.linearization = linearize(self.model, self.data, x_pred, self.plan, self.d_hat,
                                       self.prev_eta_d)

    def observed_state(self) -> np.ndarray:
        """The observer's x_{k-1}: the state measured at the last sample, with the lag [x,
        tau_hat + d_hat] (the applied torque's estimate then, and d acting with it; C:
        observer.c)."""
        if self.applied_torque is None:
            return self.observed_x
        return np.concatenate([self.observed_x, self.observed_applied + self.d_hat])

    def prediction_state(self, x) -> np.ndarray:
        """The measured x (6), with the lag [x, tau_hat]: the estimate of the applied torque
        (plus d_hat with a [disturbance] table: the state's torque is the net one)."""
        if self.applied_torque is None:
            return x
        return np.concatenate([x, net_torque(self.applied_torque, self.d_hat)])

    def feedback(self, x, eta_d) -> tuple[np.ndarray, RtiTrace]:
        """One feedback, in the phases of the C's rti_feedback (ladder.c): the linearization
        of this sample, the subproblems, the rungs below a certified plan, the torque."""
        eta_d = toward_heading(eta_d, x)  # the short way (generator/controllers/heading.py)
        x, in_flight, measured_applied, reset = self.measured_state(x)
        eps = self.design.eps(eta_d)
        trace = RtiTrace(eps=eps, disturbance=None if self.d_hat is None else self.d_hat.copy(),
                         disturbance_reset=reset)
        lin, spent, resumed = self.sample_linearization(x, eta_d)
        trace.resumed = resumed is not None
        lin, spent, solved, applied = self.solve_subproblems(trace, x, eta_d, eps, lin, spent,
                                                             resumed)
        trace.work = spent.work
        if not solved and trace.subproblems:
            self.keep_iterate(trace, eta_d, lin)
        if applied is None:
            applied = self.fall_back(trace, x, eta_d, eps, solved)
        # NaN only comes from a state far outside the model's domain (W singular): 0 then.
        u = np.clip(np.where(np.isnan(applied), 0.0, applied), -self.u_max, self.u_max)
        trace.u = u
        self.prev_x, self.prev_u, self.prev_eta_d = x, u, eta_d
        # The torque that acts over the coming sample: u, or with the delay the one in flight.
        self.acted_u = in_flight if self.config.controller.input_delay_steps else u
        if self.applied_torque is not None:
            trace.applied_torque = measured_applied
            self.applied_torque = (self.lag_factor * self.applied_torque
                                   + (1.0 - self.lag_factor) * self.acted_u)
        self.last_trace = trace
        return u, trace

    def measured_state(self, x):
        """The state the subproblems start from (C: api.c, before rti_feedback): the
        disturbance observer's update (a [disturbance] table), the measured x with the lag's
        estimate of the applied torque (an [actuator] table), predicted over the input delay
        with the torque in flight. (x, the torque in flight, the lag's estimate measured now,
        whether the estimate was reset)."""
        x = np.asarray(x, dtype=float)
        reset = False
        if self.d_hat is not None:
            if self.observed_x is not None:
                self.d_hat, reset = observe(self.model, self.design.estimator, self.d_hat,
                                            self.observed_state(), self.acted_u, x)
            self.observed_x = x
            self.observed_applied = (None if self.applied_torque is None
                                     else self.applied_torque.copy())
        measured_applied = None if self.applied_torque is None else self.applied_torque.copy()
        x = self.prediction_state(x)
        in_flight = self.prev_u if self.prev_u is not None else np.zeros(NU)
        if self.config.controller.input_delay_steps:
            # The torque computed now takes effect one sample later: plan from the state
            # then, predicted with the torque in flight (zero before the first one).
            x = self.predict(x, in_flight)
        return x, in_flight, measured_applied, reset

    def sample_linearization(self, x, eta_d):
        """The linearization the first subproblem is solved on (C: sample_linearization): the
        one prepare made, or without one the saturated CTC law rolled out from x. The first
        solve resumes the last sample's stopped QP, for the same set point; for another one,
        the plan (shifted by prepare) is linearized from x instead, charged. (lin, the budget
        spent, the stopped search to resume or None)."""
        if self.linearization is None:
            self.plan = self.initial_plan(x, eta_d)
            self.active, self.lam = qp.WorkingSet(), 0.0
            self.resume = None
            self.linearization = linearize(self.model, self.data, x, self.plan, self.d_hat,
                                           eta_d)
        lin, self.linearization = self.linearization, None  # used by this sample
        spent = Spent()
        resumed = self.resume[2] if self.resume is not None else None
        if self.resume is not None and not np.array_equal(self.resume[1], eta_d):
            resumed = None
            spent = Spent(work=self.work_linearization)
            lin = linearize(self.model, self.data, x, self.plan, self.d_hat, eta_d)
        self.resume = None
        return lin, spent, resumed

    def solve_levels(self, sub: QcqpData, spent: Spent, resumed):
        """The relaxation levels of one subproblem, state limits first (C: solve_levels):
        from start_level, the terminal set relaxed alone (same rows, same warm start), then
        the state rows too, until one gives a plan or STATE_SOFT was tried. (its Subproblem,
        the budget spent, the stopped search still to resume)."""
        rti = self.config.rti
        record = None
        for level in range(self.start_level, STATE_SOFT + 1):
            failed = record.failed + [record.result] if record else []
            if level == STATE_SOFT:
                problem = soft_qcqp(self.data, sub)
                # Warm-started where the relaxed search stopped (with s = 0), the
                # multiplier at its cap.
                result = self.solve(problem, soft_working_set(self.data, record.result.qp.active),
                                    self.data.terminal_penalty, self.data.terminal_penalty,
                                    spent)
            else:
                problem = sub
                # After a failed hard search, the relaxed one takes no multiplier step.
                budget = (replace(spent, multiplier_steps=rti.multiplier_steps)
                          if level == TERMINAL_SOFT and self.start_level == HARD else spent)
                result = self.solve(sub, self.active, self.lam, np.inf if level == HARD
                                    else self.data.terminal_penalty, budget, resumed)
                resumed = None
            spent = spent.after(result)
            record = Subproblem(problem, result, None, level, failed)
            if _has_solution(result):
                break
        return record, spent, resumed

    def accept_subproblem(self, trace: RtiTrace, record: Subproblem) -> None:
        """A solved subproblem (C: accept_subproblem): its slacks, the warm start and the
        level the next one starts at, and its plan."""
        result = record.result
        soft = record.level != HARD
        if record.level == STATE_SOFT:
            # The soft QP's working set does not fit the hard QP: the next one starts cold.
            self.active, self.lam = qp.WorkingSet(), 0.0
            trace.state_slack = float(result.z[self.data.nz])
        else:
            self.active, self.lam = result.qp.active, result.lam
        if soft:
            trace.terminal_slack = max(float(result.h), 0.0)
        # RTI continuation: while the terminal set stays out of reach, the next subproblem
        # starts relaxed (it still returns the hard solution when one exists with an
        # ellipsoid multiplier below the cap).
        self.start_level = TERMINAL_SOFT if soft and result.h > 0.0 else HARD
        z = np.clip(result.z[:self.data.nz], -1.0, 1.0)
        self.plan = z.reshape(self.data.N, NU) * self.u_max

    def certify_plan(self, trace: RtiTrace, record: Subproblem, x, eta_d, eps) -> bool:
        """The plan rolled through the nonlinear model and tested (12b)-(12c) (C:
        certify_plan): certified, it is applied, its cost compared with the shifted last
        certified plan's, and kept as the certified plan."""
        record.check = check_plan(self.model, self.config, self.design, x, self.plan, eta_d,
                                  eps, self.d_hat)
        if not record.check.certified:
            return False
        trace.status = statuses.CERTIFIED
        if self.certified_for(eta_d):
            candidate = self.shifted(self.certified_plan, x, eta_d)
            cost = check_plan(self.model, self.config, self.design, x, candidate, eta_d, eps,
                              self.d_hat).cost
            trace.cost_decrease_failed = record.check.cost > cost
        self.certified_plan = self.plan.copy()
        self.certified_eta_d = eta_d.copy()
        return True

    def keep_limits_after_state_soft(self, lin: Linearization, x, eta_d, eps) -> None:
        """State limits first: the least-violation plan is the linearized model's; when its
        rollout leaves the limits and the rollout of the plan this subproblem was linearized
        along keeps them, that plan stays (C: keep_limits_after_state_soft)."""
        along = (lin.z_bar * np.tile(self.u_max, self.data.N)).reshape(self.data.N, NU)
        if _keeps_limits(check_plan(self.model, self.config, self.design, x, along, eta_d,
                                    eps, self.d_hat)):
            self.plan = along

    def solve_subproblems(self, trace: RtiTrace, x, eta_d, eps, lin: Linearization,
                          spent: Spent, resumed):
        """The subproblems, relinearized along the last plan while it is not certified (C:
        solve_subproblems): at most rti.max_linearizations within the work budget; they stop
        at one without a solution, and after a relaxed one unless its rollout leaves the state
        limits (relinearizing does not make an infeasible subproblem feasible; it only
        corrects a relaxed plan whose nonlinear rollout leaves them). (the last
        linearization, the budget spent, whether one was solved, the certified plan's torque
        or None)."""
        solved = False  # a subproblem's plan is in self.plan
        for j in range(self.config.rti.max_linearizations):
            if j > 0:
                if spent.work + self.work_linearization > self.max_work:
                    break  # the work budget does not cover another subproblem
                spent = replace(spent, work=spent.work + self.work_linearization)
                lin = linearize(self.model, self.data, x, self.plan, self.d_hat, eta_d)
            sub = feedback_qp(self.data, lin, x, eta_d, eps, self.d_hat)
            record, spent, resumed = self.solve_levels(sub, spent, resumed)
            trace.subproblems.append(record)
            if not _has_solution(record.result):
                break
            self.accept_subproblem(trace, record)
            solved = True
            if self.certify_plan(trace, record, x, eta_d, eps):
                return lin, spent, solved, self.plan[0]
            if record.level == STATE_SOFT and not _keeps_limits(record.check):
                self.keep_limits_after_state_soft(lin, x, eta_d, eps)
            if record.level == STATE_SOFT or (record.level == TERMINAL_SOFT
                                              and _keeps_limits(record.check)):
                break
        return lin, spent, solved, None

    def fall_back(self, trace: RtiTrace, x, eta_d, eps, solved: bool) -> np.ndarray:
        """The rungs below a certified plan (C: fall_back): the last certified plan shifted,
        only while x keeps the state limits its rollout was certified with and its rollout
        from x still passes the check (a vehicle off the plan's prediction, by a torque or a
        lag the model does not have, is evidence that its certificate no longer holds;
        docs/method.md §9, §12.6); the last subproblem's plan, uncertified; with none solved,
        continue_unsolved."""
        if self.certified_for(eta_d) and self.within_state_limits(x):
            shifted = self.shifted(self.certified_plan, x, eta_d)
            if check_plan(self.model, self.config, self.design, x, shifted, eta_d, eps,
                          self.d_hat).certified:
                self.certified_plan = shifted
                trace.status = statuses.FALLBACK_SHIFTED
                return self.certified_plan[0]
        self.certified_plan = None
        if solved:
            trace.status = statuses.FALLBACK_UNCERTIFIED
            return self.plan[0]
        applied, trace.status = self.continue_unsolved(x, eta_d, eps)
        return applied

    def keep_iterate(self, trace: RtiTrace, eta_d, lin: Linearization) -> None:
        """No subproblem solved within the step's budget: the next sample continues the
        active-set iteration from where this one stopped, whatever this sample applies (C:
        keep_iterate, called as the relaxed search fails). When the stopped QP ran out of
        iterations and the least-violation solve after it did no work (the solver's factors
        are still that QP's), the next sample resumes it on this linearization."""
        # The failed subproblem tried every level up to STATE_SOFT: the one before it is
        # TERMINAL_SOFT, whose working set fits the hard QP (C: keep_iterate).
        # Only a search cut short by its budget goes on: an INFEASIBLE one's multipliers run
        # off along the dual's ray (C: keep_iterate).
        stopped = trace.subproblems[-1].failed[-1]
        multipliers = np.abs(np.concatenate([stopped.qp.y_rows, stopped.qp.y_bounds]))
        if stopped.status == qp.MAX_ITERATIONS and np.all(multipliers < KEPT_MULTIPLIER_MAX):
            self.active, self.lam = stopped.qp.active, stopped.lam
            if stopped.resumable and trace.subproblems[-1].result.work == 0:
                self.resume = (lin, eta_d.copy(), stopped)
        self.start_level = TERMINAL_SOFT

    def continue_unsolved(self, x, eta_d, eps):
        """No subproblem solved and no certified plan to shift: the plan the sample was
        linearized along (the last plan, shifted) while its rollout from x keeps the state
        limits, else the fallback law."""
        if _keeps_limits(check_plan(self.model, self.config, self.design, x, self.plan,
                                    eta_d, eps, self.d_hat)):
            return self.plan[0], statuses.FALLBACK_UNCERTIFIED
        # With the lag: the motors' torque at the start of the sample (the state's is the net
        # torque, tau_hat + d_hat with a [disturbance] table).
        applied = None if self.applied_torque is None else (
            x[6:] if self.d_hat is None else x[6:] - self.d_hat)
        return (self.fallback_law.torque(self.model, x, eta_d, self.d_hat, applied),
                statuses.FALLBACK_LAW)

    def step(self, x, eta_d) -> StepResult:
        start = time.perf_counter()
        self.prepare()
        u, trace = self.feedback(x, eta_d)
        elapsed = (time.perf_counter() - start) * 1e6
        cost = next((s.check.cost for s in reversed(trace.subproblems) if s.check), np.nan)
        return StepResult(
            u=u, status=trace.status, eps=trace.eps, solve_us=elapsed,
            solves=len(trace.subproblems),
            details={
                "qp_iterations": sum(r.iterations for s in trace.subproblems
                                     for r in s.solves()),
                "multiplier_steps": sum(r.multiplier_steps for s in trace.subproblems
                                        for r in s.solves()),
                "work": trace.work,
                "cost": cost,
                "state_slack": trace.state_slack,
                "terminal_slack": trace.terminal_slack,
                "cost_decrease_failed": float(trace.cost_decrease_failed),
                **({} if trace.disturbance is None else {
                    "disturbance": trace.disturbance,
                    "disturbance_reset": float(trace.disturbance_reset)}),
                **({} if trace.applied_torque is None else {
                    "applied_torque": trace.applied_torque}),
            })


def make(config: Config, **options) -> PythonRtiController:
    return PythonRtiController(config)
