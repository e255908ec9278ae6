"""python-rti: the SQP-RTI reference controller, its fallback ladder, and its closed loop on
the paper and steps scenarios."""
import dataclasses

import numpy as np
import pytest

from attitude_nmpc.reference import qp
from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers import python_rti
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.simulation.plant import euler_rates, integrate_sample
from attitude_nmpc.problem.subproblem import (STATE_SOFT, TERMINAL_SOFT, QcqpData, soft_qcqp,
                                              soft_working_set)
from attitude_nmpc.simulation.scenarios import jumps, paper, steps

from helpers.limits import assert_limits_kept_without_the_law
from helpers.paths import PAPER_TOML
from helpers.rti_steps import riding_the_limits


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module")
def riding(config):
    """The rows' former margin and no work budget (helpers.rti_steps.riding_the_limits): the
    one-step tests of the relaxed levels below need a plan on the limits and a search that
    runs to its end within the step."""
    return riding_the_limits(config)


class Recording(PythonRtiController):
    """python-rti that keeps, per step, the plan it applied when that plan was certified."""

    def reset(self):
        super().reset()
        self.applied = []

    def step(self, x, eta_d):
        result = super().step(x, eta_d)
        plan = self.certified_plan if result.status == statuses.CERTIFIED else None
        self.applied.append((np.array(x), np.array(eta_d), None if plan is None else plan.copy()))
        return result


@pytest.fixture(scope="module")
def paper_run(config):
    controller = Recording(config)
    trajectory = run_closed_loop(config, controller, paper(config), progress=False)
    return controller, trajectory


def test_prepare_keeps_the_working_set_unshifted(config):
    # docs/method.md §8.1: the next QP starts from the last working set as it is (the plan
    # is shifted, the active pattern is not).
    controller = PythonRtiController(config)
    x = np.array([0.05, -0.05, 0.0, 0.0, 0.0, 0.0])
    controller.step(x, np.array([-0.08, 0.08, 3.0]))  # far: rows and bounds become active
    active = controller.active
    assert len(active.constraints) > 0
    controller.prev_x = x
    controller.prepare()
    assert controller.active == active


@pytest.mark.slow
def test_paper_scenario_certifies_at_least_98_percent(paper_run, config):
    _, tr = paper_run
    assert tr.steps == 1500
    certified = np.count_nonzero(tr.status == statuses.CERTIFIED)
    assert certified >= 0.98 * tr.steps
    assert set(np.unique(tr.status)) <= {statuses.CERTIFIED, statuses.FALLBACK_SHIFTED,
                                         statuses.FALLBACK_LAW}
    # At most 1.3 QP subproblems per step on average, never more than the configured bound.
    assert tr.solves.mean() <= 1.3
    assert tr.solves.max() <= config.rti.max_linearizations


def test_paper_scenario_respects_every_bound_on_the_plant(paper_run, config):
    _, tr = paper_run
    cons = config.constraints
    # Torques: clipped by construction, so exactly within the bound.
    assert np.all(np.abs(tr.u) <= np.asarray(cons.torque_max))
    # States: certified plans satisfy the bounds on the RK4 model; the plant differs from one
    # RK4 step by O(delta^5) ~ 1e-10 relative, far below the 1e-3 backoff of the subproblem.
    assert np.max(np.abs(tr.eta[:, :2])) <= cons.angle_max
    assert np.max(np.abs(tr.omega[:, :2])) <= cons.rate_max


def test_certified_plans_reach_the_terminal_set_on_the_plant(paper_run, config):
    controller, _ = paper_run
    design = controller.design
    inertia = config.vehicle.inertia
    delta = config.controller.sample_time
    worst = 0.0
    for x, eta_d, plan in controller.applied[::10]:
        if plan is None:
            continue
        # Integrate the plan with the independent plant (body-rate state), from the measured x.
        eta, eta_dot = x[:3], x[3:]
        W = np.array([[1, 0, -np.sin(eta[1])],
                      [0, np.cos(eta[0]), np.sin(eta[0]) * np.cos(eta[1])],
                      [0, -np.sin(eta[0]), np.cos(eta[0]) * np.cos(eta[1])]])
        state = np.concatenate([eta, W @ eta_dot])
        for u in plan:
            state = integrate_sample(state, u, inertia, delta, substeps=20)
        x_N = np.concatenate([state[:3], euler_rates(state[0], state[1], state[3:])])
        e = x_N - np.concatenate([eta_d, np.zeros(3)])
        worst = max(worst, e @ design.S @ e / design.eps(eta_d) ** 2)
    # The plan was certified on the RK4 model with the true eps; RK4 with one step per sample
    # and the plant's 20 substeps differ by ~1e-9 relative over the horizon.
    assert worst <= 1.0 + 1e-6


def test_fallback_ladder(config, monkeypatch):
    controller = PythonRtiController(config)
    x = np.array([0.01, -0.01, 0.0, 0.1, 0.0, 0.0])
    eta_d = np.array([0.02, 0.0, 0.05])
    first = controller.step(x, eta_d)
    assert first.status == statuses.CERTIFIED
    plan = controller.certified_plan.copy()

    # No subproblem certifies any more: the previous certified plan is shifted (rung 2),
    # since its rollout from the measured state still passes the check.
    monkeypatch.setattr(python_rti, "check_plan",
                        _only_the_shifted_certified(python_rti.check_plan, controller))
    x1 = controller.model.rk4(x, first.u).full().ravel()
    second = controller.step(x1, eta_d)
    assert second.status == statuses.FALLBACK_SHIFTED
    np.testing.assert_array_equal(second.u, plan[1])
    assert second.solves == config.rti.max_linearizations

    # A new set point invalidates the shifted plan: the last subproblem's plan (rung 3).
    new_eta_d = np.array([-0.03, 0.01, 0.0])
    third = controller.step(x1, new_eta_d)
    assert third.status == statuses.FALLBACK_UNCERTIFIED
    np.testing.assert_array_equal(third.u, controller.plan[0])

    # No subproblem solves within the budget: the plan the step was linearized along (the
    # last one, shifted), whose rollout keeps the limits here (status 2, §8.11).
    failed = dataclasses.replace(controller.solve(*_any_subproblem(controller, x1, new_eta_d)),
                                 status=qp.MAX_ITERATIONS)
    monkeypatch.setattr(controller, "solve", lambda *args: failed)
    fourth = controller.step(x1, new_eta_d)
    assert fourth.status == statuses.FALLBACK_UNCERTIFIED
    np.testing.assert_array_equal(fourth.u, controller.plan[0])

    # Nothing solves and the last plan's rollout leaves the limits: the fallback law (status
    # 3), here inside its viable set and short of its limits, so the CTC law itself (up to
    # rounding of mu -> next rate -> mu).
    monkeypatch.setattr(python_rti, "check_plan", _leaving_the_limits(python_rti.check_plan))
    fifth = controller.step(x1, new_eta_d)
    assert fifth.status == statuses.FALLBACK_LAW
    np.testing.assert_array_equal(fifth.u, controller.fallback_law.torque(controller.model, x1,
                                                                          new_eta_d))
    ctc = controller.model.ctc(x1, new_eta_d).full().ravel()
    np.testing.assert_allclose(fifth.u, np.clip(ctc, -controller.u_max, controller.u_max),
                               rtol=1e-12, atol=1e-12 * controller.u_max.max())
    assert np.all(np.abs(fifth.u) <= controller.u_max)


def _any_subproblem(controller, x, eta_d):
    plan = controller.initial_plan(x, eta_d)
    lin = python_rti.linearize(controller.model, controller.data, x, plan)
    sub = python_rti.feedback_qp(controller.data, lin, x, eta_d, controller.design.eps(eta_d))
    return sub, qp.WorkingSet(), 0.0, np.inf


def _only_the_shifted_certified(check_plan, controller):
    """check_plan that certifies no subproblem's plan, only the shifted certified plan (when
    its real check passes)."""
    def check(model, config, design, x, plan, eta_d, *args, **kwargs):
        result = check_plan(model, config, design, x, plan, eta_d, *args, **kwargs)
        shifted = (controller.certified_plan is not None
                   and np.array_equal(plan, controller.shifted(controller.certified_plan, x,
                                                               eta_d)))
        return type(result)(**{**result.__dict__, "certified": result.certified and shifted})
    return check


def test_the_shifted_plan_is_dropped_when_its_rollout_from_x_fails_the_check(config,
                                                                              monkeypatch):
    """Rung 1 only while the shifted plan's rollout from the measured state still passes the
    check: a vehicle pushed off the plan's prediction (here a roll rate 0.5 rad/s off, as an
    unknown torque or lag makes it) gets the fresh subproblem's plan (rung 2) instead of an
    open-loop continuation (docs/method.md §12.6)."""
    controller = PythonRtiController(config)
    x = np.array([0.01, -0.01, 0.0, 0.1, 0.0, 0.0])
    eta_d = np.array([0.02, 0.0, 0.05])
    first = controller.step(x, eta_d)
    assert first.status == statuses.CERTIFIED
    monkeypatch.setattr(python_rti, "check_plan",
                        _only_the_shifted_certified(python_rti.check_plan, controller))
    x1 = controller.model.rk4(x, first.u).full().ravel() + np.array([0, 0, 0, 0.5, 0, 0])
    assert controller.within_state_limits(x1)
    candidate = controller.shifted(controller.certified_plan, x1, eta_d)
    assert not python_rti.check_plan(controller.model, config, controller.design, x1,
                                     candidate, eta_d, controller.design.eps(eta_d)).certified
    second = controller.step(x1, eta_d)
    assert second.status == statuses.FALLBACK_UNCERTIFIED
    np.testing.assert_array_equal(second.u, controller.plan[0])
    assert controller.certified_plan is None


def _leaving_the_limits(check_plan):
    def check(*args, **kwargs):
        result = check_plan(*args, **kwargs)
        return type(result)(**{**result.__dict__, "certified": False, "angle_ratio": 1.5})
    return check


@pytest.fixture(scope="module")
def steps_run(config):
    controller = PythonRtiController(config)
    return run_closed_loop(config, controller, steps(config), progress=False)


@pytest.mark.slow
def test_steps_scenario_runs_safely_through_infeasible_jumps(steps_run, config):
    tr = steps_run
    assert tr.steps == 1500
    assert np.all(np.isfinite(tr.u)) and np.all(np.isfinite(tr.eta))
    assert np.all(np.abs(tr.u) <= np.asarray(config.constraints.torque_max))
    documented = {s.code for s in statuses.STATUSES}
    assert set(np.unique(tr.status)) <= documented
    # The jumps make the OCP infeasible: the least-violation plans are applied then.
    uncertified = np.count_nonzero(tr.status == statuses.FALLBACK_UNCERTIFIED)
    assert uncertified > 0
    assert np.count_nonzero(tr.status == statuses.CERTIFIED) >= 0.85 * tr.steps
    # The soft subproblem keeps the state bounds first: its plans satisfy the linearized rows
    # with the 1e-3 backoff, and the linearization error over one sample is below it.
    cons = config.constraints
    assert np.max(np.abs(tr.eta[:, :2])) <= cons.angle_max * (1 + 1e-3)
    assert np.max(np.abs(tr.omega[:, :2])) <= cons.rate_max * (1 + 1e-3)


def test_soft_subproblem_is_exact_on_a_feasible_problem(config):
    """With penalties above the multipliers, the soft subproblem has the hard solution."""
    controller = PythonRtiController(config)
    x = np.array([0.005, -0.005, 0.025, 0.1, -0.05, 0.15])
    eta_d = np.array([0.02, -0.01, 0.1])
    sub, *_ = _any_subproblem(controller, x, eta_d)
    hard = controller.solve(sub, qp.WorkingSet(), 0.0, np.inf)
    assert hard.status == qp.SOLVED and hard.lam > 0.0  # the terminal set is active
    data = dataclasses.replace(controller.data, state_penalty=1e4,
                               terminal_penalty=10.0 * hard.lam)
    soft = controller.solve(python_rti.soft_qcqp(data, sub), qp.WorkingSet(), 0.0,
                            data.terminal_penalty)
    assert soft.status == qp.SOLVED
    assert soft.z[-1] == 0.0  # no slack: its lower bound is active
    # Both are solutions of the same strictly convex problem, to the band 1e-6 of the search.
    np.testing.assert_allclose(soft.z[:-1], hard.z, atol=1e-5)


def test_an_unreachable_terminal_set_is_relaxed_before_the_state_limits(riding):
    """From rest to (0.95, -0.95) angle_max and 3 rad of yaw the OCP is infeasible, but the
    state limits are not: the terminal set alone is relaxed (TERMINAL_SOFT, no state slack).
    The hard search stops at its first QP (its residual model's root is beyond what 3
    multiplier steps reach), and the relaxed search after it takes no multiplier step: its
    plan is the QP at the starting multiplier, which keeps the limits."""
    controller = PythonRtiController(riding)
    angle = riding.constraints.angle_max
    result = controller.step(np.zeros(6), np.array([0.95 * angle, -0.95 * angle, 3.0]))
    trace = controller.last_trace
    assert result.status == statuses.FALLBACK_UNCERTIFIED
    assert [s.level for s in trace.subproblems] == [TERMINAL_SOFT]
    hard, relaxed = trace.subproblems[0].solves()
    assert (hard.status, hard.multiplier_steps) == (qp.MAX_ITERATIONS, 0)
    assert relaxed.multiplier_steps == 0 and relaxed.lam == hard.lam == 0.0
    assert trace.state_slack == 0.0 and trace.terminal_slack > 1.0
    check = trace.subproblems[0].check
    assert check.angle_ratio <= 1.0 and check.rate_ratio <= 1.0
    # The terminal set stayed out of reach: the next subproblem starts relaxed.
    assert controller.start_level == TERMINAL_SOFT


def test_a_relaxed_plan_that_leaves_the_state_limits_is_relinearized(riding):
    """A subproblem that starts relaxed (the terminal set out of reach on the step before)
    searches the multiplier up to its cap; from rest toward the same set point, that plan's
    nonlinear rollout leaves the rate limit by ~2 %, and the plan is relinearized until its
    rollout keeps the limits."""
    controller = PythonRtiController(riding)
    controller.start_level = TERMINAL_SOFT
    angle = riding.constraints.angle_max
    result = controller.step(np.zeros(6), np.array([0.95 * angle, -0.95 * angle, 3.0]))
    trace = controller.last_trace
    assert result.status == statuses.FALLBACK_UNCERTIFIED
    assert [s.level for s in trace.subproblems] == [TERMINAL_SOFT] * len(trace.subproblems)
    assert all(s.failed == [] for s in trace.subproblems)
    assert trace.subproblems[0].result.status == qp.PENALIZED
    assert trace.state_slack == 0.0 and trace.terminal_slack > 1.0
    assert trace.subproblems[0].check.rate_ratio > 1.0
    last = trace.subproblems[-1].check
    assert len(trace.subproblems) >= 2
    assert last.angle_ratio <= 1.0 and last.rate_ratio <= 1.0


def test_state_rows_are_relaxed_only_when_they_cannot_be_met(config):
    """Beyond the roll limit and moving outward, no torque keeps the limits: the state rows
    are relaxed too (STATE_SOFT), with a positive slack."""
    controller = PythonRtiController(config)
    cons = config.constraints
    x = np.array([1.05 * cons.angle_max, 0.0, 0.0, 1.2 * cons.rate_max, 0.0, 0.0])
    result = controller.step(x, np.zeros(3))
    trace = controller.last_trace
    assert result.status == statuses.FALLBACK_UNCERTIFIED
    assert [s.level for s in trace.subproblems] == [STATE_SOFT]
    assert [r.status for r in trace.subproblems[0].failed] == [qp.INFEASIBLE] * 2
    assert trace.state_slack > 0.01
    assert np.all(np.abs(result.u) <= controller.u_max)


def test_the_soft_working_set_names_the_same_constraints(config):
    """soft_working_set maps each constraint of the hard QP to the one of soft_qcqp that is
    the same constraint at s = 0 (a row's side to the soft row of that side, a bound to the
    bound on the same z_j), in order, and appends the slack's bound s >= 0."""
    data = PythonRtiController(config).data
    nz, m = data.nz, data.nrows
    rng = np.random.default_rng(3)
    lbA = -rng.uniform(0.5, 1.0, m)
    hard = QcqpData(H=np.eye(nz), g=rng.normal(size=nz), A=rng.normal(size=(m, nz)), lbA=lbA,
                    ubA=lbA + rng.uniform(0.5, 2.0, m), lb=-np.ones(nz), ub=np.ones(nz),
                    Lq=rng.normal(size=(6, nz)), cq=rng.normal(size=6))
    soft = soft_qcqp(data, hard)
    picked = rng.permutation(m + nz)[:nz]
    active = qp.WorkingSet(tuple(int(c) for c in picked),
                           tuple(int(v) for v in rng.choice([qp.LOWER, qp.UPPER], nz)))
    warm = soft_working_set(data, active)
    assert len(warm.constraints) == nz + 1
    assert (warm.constraints[-1], warm.sides[-1]) == (2 * m + nz, qp.LOWER)
    assert soft.lb[nz] == 0.0
    assert warm.sides[:-1] == active.sides
    for c, side, c_soft in zip(active.constraints, active.sides, warm.constraints):
        if c < m:
            np.testing.assert_array_equal(soft.A[c_soft, :nz], hard.A[c])
            bound = (soft.ubA, hard.ubA) if side == qp.UPPER else (soft.lbA, hard.lbA)
            assert bound[0][c_soft] == bound[1][c]
        else:
            assert c_soft - 2 * m == c - m


def test_the_least_violation_subproblem_allows_less_violation_at_each_later_stage(config):
    """soft_qcqp weighs the slack in the rows of stage k by state_slack_decay^(k-1): with
    0.3, a plan that must exceed a limit by v at stage 1 may exceed it by at most 0.3 v at
    stage 2, 0.09 v at stage 3, ... (the C's STATE_SLACK_WEIGHTS are these numbers); with
    the default 1, by v at every stage."""
    decayed = dataclasses.replace(config, rti=dataclasses.replace(config.rti,
                                                                  state_slack_decay=0.3))
    data = PythonRtiController(decayed).data
    nz, m = data.nz, data.nrows
    rng = np.random.default_rng(5)
    hard = QcqpData(H=np.eye(nz), g=np.zeros(nz), A=rng.normal(size=(m, nz)),
                    lbA=-np.ones(m), ubA=np.ones(m), lb=-np.ones(nz), ub=np.ones(nz),
                    Lq=rng.normal(size=(6, nz)), cq=rng.normal(size=6))
    soft = soft_qcqp(data, hard)
    expected = np.array([0.3 ** (i // 4) for i in range(m)])  # 4 rows per stage
    np.testing.assert_array_equal(data.state_slack_weights, [0.3 ** k for k in range(data.N)])
    np.testing.assert_array_equal(soft.A[0::2, nz], -expected)
    np.testing.assert_array_equal(soft.A[1::2, nz], expected)
    default = PythonRtiController(config).data
    np.testing.assert_array_equal(default.state_slack_weights, np.ones(data.N))
    np.testing.assert_array_equal(soft_qcqp(default, hard).A[0::2, nz], -np.ones(m))


@pytest.mark.parametrize("x_of_limits, iterations", [
    ((1.05, 0.0, 0.0, 1.2, 0.0, 0.0), (4, 2)),
    ((1.02, -0.9, 0.3, 1.0, -0.9, 2.0), (12, 10)),
])
def test_the_least_violation_subproblem_starts_where_the_relaxed_search_stopped(
        riding, x_of_limits, iterations):
    """STATE_SOFT is warm-started with the working set where the failed relaxed search
    stopped (soft_working_set), at the multiplier's cap: the same solution as from a cold
    start, in fewer active-set iterations (measured: 2 instead of 4, 10 instead of 12; on
    `crazyflie.toml`'s `jumps` the step that took 54 iterations cold and ran out of the
    budget takes 2), and in one QP where the terminal set is out of reach (PENALIZED), where
    the search from lam = 0 takes a multiplier step to the same plan."""
    controller = PythonRtiController(riding)
    cons = riding.constraints
    scale = np.array([cons.angle_max, cons.angle_max, 1.0, cons.rate_max, cons.rate_max, 1.0])
    controller.step(np.array(x_of_limits) * scale, np.zeros(3))
    subproblem = controller.last_trace.subproblems[0]
    assert subproblem.level == STATE_SOFT
    warm_start = soft_working_set(controller.data, subproblem.failed[-1].qp.active)
    cap = controller.data.terminal_penalty
    warm = controller.solve(subproblem.qcqp, warm_start, cap, cap)
    cold = controller.solve(subproblem.qcqp, qp.WorkingSet(), cap, cap)
    from_zero = controller.solve(subproblem.qcqp, warm_start, 0.0, cap)
    assert warm.iterations == subproblem.result.iterations  # the controller's solve
    assert (cold.iterations, warm.iterations) == iterations
    assert warm.status == cold.status == from_zero.status == qp.PENALIZED
    assert (warm.multiplier_steps, from_zero.multiplier_steps) == (0, 1)
    # One strictly convex QP at the same multiplier: rounding only (measured 5.5e-10).
    np.testing.assert_allclose(warm.z, cold.z, atol=1e-8)
    np.testing.assert_allclose(warm.z, from_zero.z, atol=1e-8)
    assert warm.z[-1] > 0.05  # a positive state slack


@pytest.mark.slow
def test_jumps_keep_the_state_limits_with_no_fallback_law(config):
    """Issue 11: set points jumping across the envelope every 0.5 s, on the nominal plant."""
    tr = run_closed_loop(config, PythonRtiController(config), jumps(config), progress=False)
    assert_limits_kept_without_the_law(tr, config)
