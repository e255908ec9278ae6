"""The QCQP's work budget (solve_qcqp's max_work, c_runtime/qp/qcqp.h NMPC_RT_QCQP_WORK_*)
and its resumed QP (solve_qcqp's resume): every part is charged before it runs, a search
never spends more than its budget, a larger budget changes nothing, and a QP stopped on its
iteration limit continues in the next search without a new factorization."""
from __future__ import annotations

import numpy as np
import pytest

from attitude_nmpc.reference import qp
from helpers.qp_problems import attitude_qcqp, random_qcqp

TOLERANCE = 1e-6
PENALTY = 1e3  # a soft terminal set, as the relaxed subproblem's (lam_max)


def searches(seed: int, count: int, **options):
    """(problem, Lq, cq, r2, unlimited result) for QCQPs of the subproblem's size (n = 15,
    m = 20), half shaped like it, half random with more active rows."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        problem, Lq, cq, r2 = attitude_qcqp(rng) if k % 2 == 0 else random_qcqp(rng, 15, 20)
        yield problem, Lq, cq, r2, qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE,
                                                 **options)


def test_a_qp_at_zero_costs_its_setup_and_its_iterations():
    for problem, Lq, cq, r2, result in searches(201, 40, max_multiplier_steps=0):
        warm = qp.solve_qp(qp.QPProblem(**{**problem.__dict__, "g": 1.1 * problem.g})).active
        warm_started = qp.solve_qcqp(problem, Lq, cq, r2, warm_start=warm, tolerance=TOLERANCE,
                                     max_multiplier_steps=0)
        assert result.work == qp.WORK_QP + qp.WORK_ITERATION * result.iterations
        assert warm_started.work == (qp.WORK_QP + qp.WORK_WARM_START * len(warm.constraints)
                                     + qp.WORK_ITERATION * warm_started.iterations)


def test_a_search_never_spends_more_than_its_budget_and_enough_changes_nothing():
    stopped = 0
    for problem, Lq, cq, r2, full in searches(203, 60, max_multiplier_steps=3):
        assert full.multiplier_steps > 0 or full.work == (
            qp.WORK_QP + qp.WORK_ITERATION * full.iterations)
        for budget in (10, 30, 50, 80, full.work - 1):
            limited = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE,
                                    max_multiplier_steps=3, max_work=max(budget, 0))
            assert limited.work <= max(budget, 0)
            assert limited.iterations <= full.iterations
            stopped += limited.status != full.status
        # The work of the QP's last pass (the optimality test, or the step that finds the
        # constraints infeasible) is in WORK_QP, but that pass needs an iteration's room.
        same = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE, max_multiplier_steps=3,
                             max_work=full.work + qp.WORK_ITERATION)
        assert (same.status, same.iterations, same.multiplier_steps, same.work) == (
            full.status, full.iterations, full.multiplier_steps, full.work)
        np.testing.assert_array_equal(same.z, full.z)
    assert stopped >= 150  # the small budgets do stop searches (measured: 228 of 300 runs)


def test_a_budget_below_the_first_qp_leaves_the_search_where_it_started():
    rng = np.random.default_rng(205)
    problem, Lq, cq, r2 = random_qcqp(rng, 15, 20)
    warm = qp.solve_qp(problem).active
    assert len(warm.constraints) > 0
    result = qp.solve_qcqp(problem, Lq, cq, r2, warm_start=warm, lam_start=2.0, lam_max=PENALTY,
                           tolerance=TOLERANCE,
                           max_work=qp.WORK_QP + qp.WORK_HESSIAN - 1)  # no warm start
    assert (result.status, result.iterations, result.work, result.lam) == (
        qp.MAX_ITERATIONS, 0, 0, 2.0)
    assert result.qp.active == warm and not result.resumable
    assert np.all(result.z == 0.0)


def stopped_search(problem, Lq, cq, r2, iterations: int) -> qp.QCQPResult:
    return qp.solve_qcqp(problem, Lq, cq, r2, lam_max=PENALTY, tolerance=TOLERANCE,
                         max_iterations=iterations, max_multiplier_steps=3)


def first_qp_iterations(problem, Lq, cq, r2) -> int:
    return qp.solve_qcqp(problem, Lq, cq, r2, lam_max=PENALTY, tolerance=TOLERANCE,
                         max_multiplier_steps=0).iterations


def test_a_resumed_qp_finishes_the_stopped_search_without_a_new_factorization():
    resumed_count = 0
    for problem, Lq, cq, r2, full in searches(207, 80, lam_max=PENALTY, max_multiplier_steps=3):
        first = first_qp_iterations(problem, Lq, cq, r2)
        if first < 3:
            continue
        stopped = stopped_search(problem, Lq, cq, r2, first // 2)  # in the first QP
        assert stopped.status == qp.MAX_ITERATIONS and stopped.resumable
        assert stopped.work == qp.WORK_QP + qp.WORK_ITERATION * (first // 2)
        resumed = qp.solve_qcqp(problem, Lq, cq, r2, lam_start=stopped.lam, lam_max=PENALTY,
                                tolerance=TOLERANCE, max_multiplier_steps=3, resume=stopped)
        assert resumed.status == full.status
        assert resumed.multiplier_steps == full.multiplier_steps
        if resumed.multiplier_steps == 0:
            assert resumed.work == qp.WORK_RESUME + qp.WORK_ITERATION * resumed.iterations
        # The optimum is unique (H > 0): the resumed path ends at the same point, to rounding.
        np.testing.assert_allclose(resumed.z, full.z, rtol=0.0, atol=1e-9)
        resumed_count += 1
    assert resumed_count >= 30  # measured: 40 of the 80 searches


def test_a_resumed_qp_solves_the_next_samples_problem():
    """New g and bounds on the same H and A (the next sample on the same linearization): the
    resumed search ends at the new problem's solution."""
    resumed_count = 0
    for problem, Lq, cq, r2, full in searches(209, 80, lam_max=PENALTY, max_multiplier_steps=3):
        first = first_qp_iterations(problem, Lq, cq, r2)
        if first < 3:
            continue
        stopped = stopped_search(problem, Lq, cq, r2, first // 2)
        shift = 0.05 * np.abs(problem.ubA - problem.lbA)
        moved = qp.QPProblem(**{**problem.__dict__, "g": 1.02 * problem.g,
                                "lbA": problem.lbA + shift, "ubA": problem.ubA + shift})
        fresh = qp.solve_qcqp(moved, Lq, 0.98 * cq, r2, lam_start=stopped.lam, lam_max=PENALTY,
                              tolerance=TOLERANCE, max_multiplier_steps=3)
        resumed = qp.solve_qcqp(moved, Lq, 0.98 * cq, r2, lam_start=stopped.lam,
                                lam_max=PENALTY, tolerance=TOLERANCE, max_multiplier_steps=3,
                                resume=stopped)
        assert resumed.status == fresh.status
        if fresh.status in (qp.SOLVED, qp.PENALIZED) and resumed.lam == fresh.lam:
            np.testing.assert_allclose(resumed.z, fresh.z, rtol=0.0, atol=1e-8)
            resumed_count += 1
    assert resumed_count >= 20  # measured: 30 of the 80 searches


def test_only_a_resumable_result_can_be_resumed():
    rng = np.random.default_rng(211)
    problem, Lq, cq, r2 = attitude_qcqp(rng)
    solved = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE)
    assert not solved.resumable
    with pytest.raises(qp.QPInputError, match="resumable"):
        qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE, resume=solved)
    with pytest.raises(qp.QPInputError, match="max_work"):
        qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE, max_work=-1)


def test_the_charges_follow_the_qp_size():
    """Up to the size they were fitted at (n = 16, p = 6) the charges are the constants;
    beyond it each grows with its part's operation count (the QP's factorization as n^3,
    an iteration as n^2), rounded up, and never falls with n or p."""
    constants = qp.WorkCharges(qp.WORK_QP, qp.WORK_RESUME, qp.WORK_HESSIAN,
                               qp.WORK_WARM_START, qp.WORK_ITERATION, qp.WORK_MODEL,
                               qp.WORK_CHANGE)
    for n in range(1, 17):
        assert qp.work_charges(n, 6) == constants
    assert qp.work_charges(30, 6) == qp.WorkCharges(74, 11, 27, 6, 18, 32, 62)
    assert qp.work_charges(60, 6) == qp.WorkCharges(441, 43, 156, 18, 64, 57, 225)
    for p in (6, 9):
        previous = qp.work_charges(1, p)
        for n in range(2, 200):
            charges = qp.work_charges(n, p)
            assert all(a >= b for a, b in zip(charges.__dict__.values(),
                                               previous.__dict__.values()))
            previous = charges
    wider = qp.work_charges(15, 9)  # a 9-row ellipsoid: the Hessian and the model cost more
    assert wider.hessian > qp.WORK_HESSIAN and wider.model > qp.WORK_MODEL
    assert wider.qp == qp.WORK_QP


def test_a_larger_qp_is_charged_at_its_size():
    """At n = 30 a QP at lam = 0 costs the scaled setup and iterations."""
    charges = qp.work_charges(30, 6)
    rng = np.random.default_rng(207)
    for _ in range(20):
        problem, Lq, cq, r2 = random_qcqp(rng, 30, 40)
        result = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE,
                               max_multiplier_steps=0)
        assert result.work == charges.qp + charges.iteration * result.iterations
