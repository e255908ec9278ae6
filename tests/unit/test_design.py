"""Procedure 1 on the paper's vehicle: Table 1 as corrected in docs/method.md §6, and eps (33)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import (DISCRETE_STAGE_INFLATION, design,
                                            sampled_closed_loop_matrix)

from helpers.paths import PAPER_TOML


def assert_significant(actual, expected, digits=4):
    """actual equals each nonzero expected to `digits` significant digits: within half a
    unit of the last of those digits."""
    actual, expected = np.atleast_1d(actual), np.atleast_1d(expected)
    assert actual.shape == expected.shape
    for a, e in zip(actual.ravel(), expected.ravel()):
        unit = 10.0 ** (math.floor(math.log10(abs(e))) - (digits - 1))
        assert abs(a - e) <= 0.5 * unit, f"{a!r} is not {e!r} to {digits} significant digits"


def per_axis(matrix6, axis):
    """The 2x2 block of (angle, rate) of one axis of a 6x6 matrix."""
    i = [axis, axis + 3]
    return matrix6[np.ix_(i, i)]


def assert_axis_blocks(matrix6, block, significant=4):
    """matrix6 = block (x) I_3 in the (angle, rate) order: every axis has `block`, and
    different axes do not couple (exact zeros up to the solver's round-off)."""
    for axis in range(3):
        assert_significant(per_axis(matrix6, axis), np.asarray(block), significant)
    coupling = matrix6.copy()
    for axis in range(3):
        i = [axis, axis + 3]
        coupling[np.ix_(i, i)] = 0.0
    # Round-off of a 6x6 Lyapunov solve with O(1) entries: about 1e-15.
    assert np.max(np.abs(coupling)) <= 1e-12 * np.max(np.abs(matrix6))


@pytest.fixture(scope="module")
def paper_config():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module")
def paper(paper_config):
    return design(paper_config)


def test_C(paper):
    assert_significant(paper.C, [14.05e-6, 14e-6, 22e-6])


def test_M_is_half_the_printed_bracket(paper):
    # docs/method.md §6 item 1: Table 1 prints 2 M = [30, 44.06, 44]e-6.
    assert_significant(paper.M, [15.0e-6, 22.030e-6, 22.0e-6])


def test_eps_max(paper):
    assert_significant(paper.eps_max, 8.3047)
    # docs/method.md §6 items 1-2: yaw binds, 22e-6 eps + 22e-6 eps^2 = 17e-4; the other axes
    # have room.
    usage = (paper.C * paper.eps_max + paper.M * paper.eps_max**2) / np.array([43e-4, 43e-4,
                                                                                17e-4])
    assert usage[2] == pytest.approx(1.0, rel=1e-12)  # the root of (20), to round-off
    assert np.all(usage[:2] < 1.0)


def test_L(paper):
    assert_significant(paper.L, 9.991e-8)  # docs/method.md §6 item 3 (the table rounds to 1e-7)


def test_K_Q_R(paper):
    np.testing.assert_array_equal(paper.K, np.hstack([-0.5 * np.eye(3), -0.8 * np.eye(3)]))
    np.testing.assert_array_equal(paper.Q, np.diag([1, 1, 1, 0.1, 0.1, 0.1]))
    np.testing.assert_array_equal(paper.R, 0.01 * np.eye(3))


def test_R_star(paper):
    # docs/method.md §6 item 4: [[12.49, 4], [4, 16.39]]e-10 per axis. The off-diagonal,
    # written "4" there, is max eig(R) L K_p K_d = 0.01 * 9.991e-8 * 0.4 = 3.996e-10 to 4 digits.
    assert_axis_blocks(paper.R_star, [[12.49e-10, 3.996e-10], [3.996e-10, 16.39e-10]])
    assert_significant(per_axis(paper.R_star, 0)[0, 1], 4e-10, digits=2)


def test_P_continuous(paper):
    # docs/method.md §6 item 5: [[1.45625, 1], [1, 1.3125]] per axis (R* is negligible).
    assert_axis_blocks(paper.P_continuous, [[1.456, 1.000], [1.000, 1.3125]])


def test_invariance_lmi_largest_eigenvalue(paper):
    # docs/method.md §6 item 6
    assert_significant(paper.invariance_lmi_max_eig(), -0.392, digits=3)


def test_lyapunov_equation_37(paper):
    residual = paper.A_K.T @ paper.P_continuous + paper.P_continuous @ paper.A_K \
        + paper.Q + paper.R_star
    assert np.max(np.abs(residual)) <= 1e-12  # round-off of the solve, entries O(1)


def test_discrete_terminal_weight_solves_its_lyapunov_equation(paper):
    # docs/method.md §7: A_d' P A_d - P + (1 + inflation) delta (Q + R*) = 0.
    A_d = sampled_closed_loop_matrix(paper.K, 0.01)
    P = paper.P_discrete
    residual = A_d.T @ P @ A_d - P + (1 + DISCRETE_STAGE_INFLATION) * 0.01 * (paper.Q +
                                                                              paper.R_star)
    assert np.max(np.abs(residual)) <= 1e-12
    assert np.all(np.linalg.eigvalsh(P) > 0)
    # The discrete weight is the continuous one to O(delta) (1 % of the stage inflation
    # and the held sample): within 2 % entry by entry, and larger.
    np.testing.assert_allclose(P, paper.P_continuous, rtol=0.02, atol=1e-12)
    assert np.min(np.linalg.eigvalsh(P - paper.P_continuous)) > 0


def test_terminal_weight_in_use(paper_config, paper):
    assert paper.terminal_weight == "discrete"
    np.testing.assert_array_equal(paper.P, paper.P_discrete)
    continuous = design(paper_config.with_changes(terminal_weight="continuous"))
    np.testing.assert_array_equal(continuous.P, paper.P_continuous)


def test_terminal_weight_scale_multiplies_the_weight_in_use(paper_config, paper):
    scaled = design(paper_config.with_changes(terminal_weight_scale=10.0))
    assert scaled.terminal_weight_scale == 10.0
    np.testing.assert_array_equal(scaled.P, 10.0 * paper.P_discrete)
    # the design's own matrices are the unscaled ones: Table 1 and §7 stay reproduced
    np.testing.assert_array_equal(scaled.P_discrete, paper.P_discrete)
    np.testing.assert_array_equal(scaled.P_continuous, paper.P_continuous)
    np.testing.assert_array_equal(scaled.S, paper.S)


def test_eps_angle_term_binds(paper):
    # docs/method.md §6 item 9: with Table 1, eps (33) is the angle room
    # phi_max - max(|phi_d|, |theta_d|).
    five_deg = math.radians(5.0)
    assert paper.eps((0.0, 0.0, 0.0)) == pytest.approx(five_deg, rel=1e-15)
    assert paper.eps((0.5 * five_deg, 0.0, 0.0)) == pytest.approx(0.5 * five_deg, rel=1e-14)
    assert paper.eps((0.0, -0.9 * five_deg, 2.0)) == pytest.approx(0.1 * five_deg, rel=1e-13)
    assert paper.eps((math.radians(2.0), math.radians(-4.0), -3.0)) == \
        pytest.approx(math.radians(1.0), rel=1e-13)


def test_eps_rate_term(paper_config):
    # rate_max = 0.05 rad/s: the rate term 0.05 / sqrt(1 + sin^2 5 deg) = 0.04981 binds at
    # hover, the angle room again near the angle limit.
    slow = replace(paper_config, constraints=replace(paper_config.constraints, rate_max=0.05))
    d = design(slow)
    assert d.eps_rate_bound == pytest.approx(0.05 / math.sqrt(1 + math.sin(math.radians(5))**2),
                                             rel=1e-15)
    assert_significant(d.eps((0.0, 0.0, 0.0)), 0.04981)
    assert d.eps((math.radians(4.5), 0.0, 0.0)) == pytest.approx(math.radians(0.5), rel=1e-13)


def test_eps_max_term(paper_config):
    # Torque limits 1000 times smaller: eps_max of (20) binds everywhere but near the limit.
    weak = replace(paper_config, constraints=replace(paper_config.constraints,
                                                     torque_max=(43e-7, 43e-7, 17e-7)))
    d = design(weak)
    # 22e-6 e^2 + 22e-6 e = 17e-7: e = (-1 + sqrt(1 + 4 * 17e-7 / 22e-6)) / 2 = 0.07208.
    assert_significant(d.eps_max, 0.07208)
    assert d.eps((0.0, 0.0, 0.0)) == d.eps_max
    assert d.eps((math.radians(4.5), 0.0, 0.0)) == pytest.approx(math.radians(0.5), rel=1e-13)
