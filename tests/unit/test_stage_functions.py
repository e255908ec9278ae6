"""The code-generation stage functions (stage_functions.py) against what they stand for:
the model's RK4 step and Jacobians (with fewer operations), and the condensing products in
numpy; and their C layout (row-major inputs and outputs, casadi_c.dense_row_major)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from attitude_nmpc.codegen import stage_functions
from attitude_nmpc.codegen.casadi_c import dense_row_major
from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import build_model
from attitude_nmpc.problem.subproblem import SubproblemData
from helpers.crazyflie import without_lag
from helpers.paths import PAPER_TOML
from test_model import random_states


@pytest.fixture(scope="module", params=[PAPER_TOML, None], ids=["paper", "crazyflie"])
def vehicle(request):
    """The 6-state model's stages: paper.toml and crazyflie.toml without its lag."""
    config = load_config(request.param) if request.param else without_lag()
    d = design(config)
    return config, build_model(config, d), SubproblemData.from_design(config, d)


def test_rk4_jacobians_equal_the_model_s(vehicle):
    config, model, data = vehicle
    stage = stage_functions.rk4_jacobians(model, data.u_max)
    rng = np.random.default_rng(11)
    for x in random_states(rng, 200):
        u = rng.uniform(-1, 1, 3) * data.u_max
        x_next, A, Bu, omega_xy, Omega = (np.array(v) for v in stage(x, u))
        for ours, theirs in zip((omega_xy, Omega), model.rate_constraint(x)):
            np.testing.assert_array_equal(ours, np.array(theirs))  # the same expression
        _, A_ref, B_ref = (np.array(v) for v in model.rk4_jacobians(x, u))
        Bu_ref = B_ref * data.u_max
        # x_next: the RK4 step of the body form, the same function (test_model.py's
        # test_the_body_form_is_the_same_dynamics): delta f differs by rounding of f, so
        # x_next by rounding of x (measured: 2.3 eps of max |x| at most).
        x_ref = np.array(model.rk4(x, u))
        np.testing.assert_allclose(x_next, x_ref, rtol=0, atol=1e-15 * np.abs(x_ref).max())
        # The same chain rule in another order: each entry is a sum of some hundred rounded
        # products no larger than the largest entry, so the two agree to a few hundred eps
        # of it (measured: below 3 eps).
        np.testing.assert_allclose(A, A_ref, rtol=0, atol=1e-13 * np.abs(A_ref).max())
        np.testing.assert_allclose(Bu, Bu_ref, rtol=0, atol=1e-13 * np.abs(Bu_ref).max())


def test_rk4_step_is_that_of_rk4_jacobians(vehicle):
    """rk4_step (the C's model_rk4): rk4_jacobians' x_next bit for bit, in fewer operations
    than the model's RK4 expression."""
    _, model, data = vehicle
    step = stage_functions.rk4_step(model, data.u_max)
    stage = stage_functions.rk4_jacobians(model, data.u_max)
    rng = np.random.default_rng(15)
    for x in random_states(rng, 50):
        u = rng.uniform(-1, 1, 3) * data.u_max
        np.testing.assert_array_equal(np.array(step(x, u)), np.array(stage(x, u)[0]))
    # measured: 265 against 494 instructions (paper), 279 against 496 (crazyflie)
    assert step.n_instructions() < 0.6 * model.rk4.n_instructions()


def _known(template: ca.SX):
    """(mask, values) of a template's entries that are constant."""
    shape = (template.size1(), template.size2())
    mask, values = np.zeros(shape, dtype=bool), np.zeros(shape)
    for i in range(shape[0]):
        for j in range(shape[1]):
            if template[i, j].is_constant():
                mask[i, j], values[i, j] = True, float(ca.DM(template[i, j]))
    return mask, values


def _templates(model, data):
    """The kernels' templates: A and Bu of rk4_jacobians, Omega of rate_constraint."""
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    _, A, Bu, _, _ = stage_functions.rk4_jacobians(model, data.u_max)(x, u)
    return _known(A), _known(Bu), _known(model.rate_constraint(x)[1])


def test_the_kernels_know_the_constant_entries(vehicle):
    """known_entries: A's yaw column is e_psi (psi appears nowhere in the dynamics) and
    Omega has its zeros and the one of d omega_x / d phi_dot; Bu has none."""
    _, model, data = vehicle
    (A_mask, A_values), (Bu_mask, _), (Omega_mask, Omega_values) = _templates(model, data)
    assert A_mask.sum() == 6 and A_mask[:, 2].all()
    np.testing.assert_array_equal(A_values[:, 2], np.eye(6)[2])
    assert not Bu_mask.any()
    np.testing.assert_array_equal(Omega_mask, [[1, 0, 1, 1, 1, 0], [0, 0, 1, 1, 0, 0]])
    np.testing.assert_array_equal(Omega_values[0], [0, 0, 0, 1, 0, 0])


def test_rk4_jacobians_need_fewer_operations(vehicle):
    _, model, data = vehicle
    ours = dense_row_major("stage", stage_functions.rk4_jacobians(model, data.u_max))
    casadi = dense_row_major("model", model.rk4_jacobians)
    # Measured: 2035 against 4013 operations (paper), 2117 against 4030 (crazyflie).
    assert ours.n_instructions() < 0.55 * casadi.n_instructions()


def test_condensing_kernels_against_numpy(vehicle):
    _, model, data = vehicle
    kernels = stage_functions.condensing_kernels(model, data)
    terminal = stage_functions.terminal_kernels(2 * data.Q, data.S_factor_T.T @ data.S_factor_T)
    (A_mask, A_values), _, (Omega_mask, Omega_values) = _templates(model, data)
    rng = np.random.default_rng(12)
    # Products of a few dozen terms of size up to |inputs|^2 <= 1e2 (x 2 Q, P entries up to
    # ~1e3 here): rounding below 1e-12 of the largest entry in double.
    close = lambda a, b: np.testing.assert_allclose(np.array(a), b, rtol=0,
                                                    atol=1e-12 * max(1.0, np.abs(b).max()))
    for _ in range(20):
        A, V, LB = rng.normal(size=(6, 6)), rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
        # the kernels take the known entries as constants, never read the argument's
        A_garbage, Omega_garbage = A.copy(), rng.normal(size=(2, 6))
        A = np.where(A_mask, A_values, A)
        Omega = np.where(Omega_mask, Omega_values, Omega_garbage)
        M = rng.normal(size=(6, 6))
        Lam = M @ M.T
        garbage_upper = np.tril(Lam) + np.triu(rng.normal(size=(6, 6)), 1)
        Lambda = np.array(kernels["cost_to_go"](garbage_upper, A_garbage))
        close(Lambda, data.Q + A.T @ Lam @ A)
        np.testing.assert_array_equal(Lambda, Lambda.T)  # the lower triangle mirrored
        close(kernels["input_gain"](garbage_upper, V), Lam @ V)
        rows = np.vstack([V[:2] / data.angle_max, Omega @ V / data.rate_max])
        stack = lambda parts: np.vstack([np.array(p) for p in parts])
        out = kernels["advance"](A_garbage, V, LB, Omega_garbage)  # V_next, 3 H, 4 rows
        close(out[0], A @ V)
        close(stack(out[1:4]), 2 * LB.T @ V)
        close(stack(out[4:8]), rows)
        out = kernels["terminal"](V, LB, Omega_garbage)  # 6 rows of T V, 3 of H, 4 rows
        close(stack(out[0:6]), data.S_factor_T @ V)
        close(stack(out[6:9]), 2 * LB.T @ V)
        close(stack(out[9:13]), rows)
        d, t, rho = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        w, Bu = rng.normal(size=3), V
        close(np.array(kernels["affine_step"](A_garbage, Bu, d, w)).ravel(), A @ d - Bu @ w)
        close(np.array(kernels["gradient_step"](A_garbage, rho, t)).ravel(),
              data.Q @ t + A.T @ rho)
        close(np.array(kernels["input_gradient"](Bu, rho)).ravel(), 2 * Bu.T @ rho)
        close(np.array(kernels["terminal_gradient"](t)).ravel(), data.P_over_delta @ t)
        close(float(kernels["stage_cost"](t, w)), t @ data.Q @ t + w @ data.R @ w)
        close(float(terminal["terminal_cost"](t)), 2 * t @ data.Q @ t)
        close(float(terminal["terminal_measure"](t)), np.sum((data.S_factor_T @ t) ** 2))


def test_c_layout_is_row_major(vehicle):
    """dense_row_major: a matrix argument and result are read and written row by row. In
    CasADi's column-major storage that is the transpose: the generated function takes A' for
    A and returns (A V)' for A V."""
    _, model, data = vehicle
    advance = dense_row_major("advance",
                              stage_functions.condensing_kernels(model, data)["advance"])
    (A_mask, A_values), _, _ = _templates(model, data)
    rng = np.random.default_rng(13)
    A, V, LB, Omega = (rng.normal(size=s) for s in ((6, 6), (6, 3), (6, 3), (2, 6)))
    A = np.where(A_mask, A_values, A)
    assert (advance.size1_in(3), advance.size2_in(3)) == (6, 2)
    V_next = np.array(advance(A.T, V.T, LB.T, Omega.T)[0])
    np.testing.assert_allclose(V_next, (A @ V).T, rtol=1e-14, atol=1e-14)


def test_the_trigonometry_hoisted_out_gives_the_same_bits(vehicle):
    """rk4_with_angles: the sines and cosines first, then the rest from them: the same
    operations on the same values as rk4_jacobians (bit for bit), and the rest evaluates
    no sine or cosine (it calls no libm function in C)."""
    _, model, data = vehicle
    whole = stage_functions.rk4_jacobians(model, data.u_max)
    angles, rest = stage_functions.rk4_with_angles(model, data.u_max)
    assert angles.nnz_out(0) == stage_functions.RK4_ANGLES
    libm = (ca.OP_SIN, ca.OP_COS, ca.OP_TAN, ca.OP_EXP, ca.OP_LOG, ca.OP_POW, ca.OP_SQRT)
    assert not [k for k in range(rest.n_instructions()) if rest.instruction_id(k) in libm]
    rng = np.random.default_rng(14)
    for x in random_states(rng, 50):
        u = rng.uniform(-1, 1, 3) * data.u_max
        for a, b in zip(whole(x, u), rest(x, u, angles(x, u))):
            np.testing.assert_array_equal(np.array(a), np.array(b))
