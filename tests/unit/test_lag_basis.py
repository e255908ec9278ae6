"""The lag's change of variables (problem/lag_basis.py): z = T w with T = M D, the Hessian in
w far better conditioned than in z, and the QP's solution the same in either."""
from dataclasses import replace

import numpy as np
import pytest

from attitude_nmpc.problem import lag_basis
from attitude_nmpc.problem.model import NU
from attitude_nmpc.reference import qp

from helpers.lag_subproblems import crazyflie_lag, subproblems


@pytest.fixture(scope="module")
def setup():
    return crazyflie_lag()


def test_the_command_map_inverts_the_lag():
    """z = M v: the commands that take the applied torque through v_0, v_1, ... from tau_0 = 0
    (tau_{k+1} = a tau_k + (1 - a) u_k, exactly)."""
    a = np.array([0.87, 0.8, 0.9])
    v = np.random.default_rng(1).uniform(-1, 1, 4 * NU)
    z = lag_basis.command_map(a, 4) @ v
    tau = np.zeros(NU)
    for k in range(4):
        tau = a * tau + (1 - a) * z[NU * k:NU * (k + 1)]
        assert np.allclose(tau, v[NU * k:NU * (k + 1)], rtol=0, atol=1e-14)


def test_the_hessian_is_better_conditioned_in_w(setup):
    """H_w = T'HT, and its condition number is at least 100 times smaller than H's (measured:
    4e6 against 1e4 at the median; docs/method.md §12.4)."""
    config, design, model, data = setup
    T = data.basis.T
    for sub in subproblems(design, model, data, 10):
        expected = T.T @ sub.H @ T
        assert np.max(np.abs(sub.H_w - expected)) <= 1e-12 * np.max(np.abs(expected))
        assert np.linalg.cond(sub.H) >= 100 * np.linalg.cond(sub.H_w)
        assert np.allclose(sub.Lq_w, sub.Lq @ T, rtol=0, atol=1e-12 * np.max(np.abs(sub.Lq_w)))


def test_the_qcqp_solution_is_the_same_in_either_basis(setup):
    """The QCQP with and without the change of variables: the same status, and where it has
    a solution the same z up to H's conditioning in double (cond 4e6: 1e-8 u_max is a hundred
    times its rounding). These hard searches are all INFEASIBLE (the terminal set out of
    reach), certified in either basis; their z is the last iterate, which follows the
    multiplier's path (its scale is taken in w with the change, qcqp.c), so z is compared on
    the relaxed searches that the ladder solves next (lam_max = crazyflie.toml's terminal
    penalty, 1: PENALIZED; measured within 2e-13)."""
    config, design, model, data = setup
    for sub in subproblems(design, model, data, 10):
        plain = qp.QPProblem(sub.H, sub.g, sub.A, sub.lbA, sub.ubA, sub.lb, sub.ub)
        changed = replace(plain, T=sub.T, H_w=sub.H_w)
        a = qp.solve_qcqp(plain, sub.Lq, sub.cq, 1.0)
        b = qp.solve_qcqp(changed, sub.Lq, sub.cq, 1.0, Lq_w=sub.Lq_w)
        assert a.status == b.status == qp.INFEASIBLE
        a = qp.solve_qcqp(plain, sub.Lq, sub.cq, 1.0, lam_max=1.0)
        b = qp.solve_qcqp(changed, sub.Lq, sub.cq, 1.0, Lq_w=sub.Lq_w, lam_max=1.0)
        assert a.status == b.status == qp.PENALIZED
        assert np.max(np.abs(a.z - b.z)) <= 1e-8
