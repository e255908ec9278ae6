"""The shared OCP (ocp.py): layout, constraints and cost on hand-checked plans, checked
against direct numpy evaluations of (11), (12b), (12c) and (A.2)-(A.3)."""
import math

import casadi as ca
import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import as_array, build_model
from attitude_nmpc.problem.ocp import Plan, build_ocp

from helpers.paths import PAPER_TOML

CONFIG = load_config(PAPER_TOML)
DESIGN = design(CONFIG)
MODEL = build_model(CONFIG, DESIGN)
OCP = build_ocp(CONFIG, DESIGN, MODEL)
N = CONFIG.controller.horizon_steps
DT = CONFIG.controller.sample_time
ANGLE_MAX = CONFIG.constraints.angle_max
RATE_MAX = CONFIG.constraints.rate_max
U_MAX = np.array(CONFIG.constraints.torque_max)
NLP_F = ca.Function("f", [OCP.nlp["x"], OCP.nlp["p"]], [OCP.nlp["f"]])
NLP_G = ca.Function("g", [OCP.nlp["x"], OCP.nlp["p"]], [OCP.nlp["g"]])

# Sums of a few hundred double products of O(1) numbers: 1e-12 relative is ~1e4 ulp.
ROUNDING = 1e-12


def numpy_rollout(x0, u):
    xs = [np.asarray(x0, dtype=float)]
    for u_k in u:
        xs.append(as_array(MODEL.rk4(xs[-1], u_k)))
    return np.array(xs)


def numpy_cost(xs, u, eta_d):
    """(11) discretized: delta sum_{k<N} (e_k' Q e_k + u_k' R u_k) + e_N' P e_N."""
    x_e = np.concatenate([eta_d, np.zeros(3)])
    q, r = np.array(CONFIG.controller.Q), np.array(CONFIG.controller.R)
    total = 0.0
    for k in range(N):
        e = xs[k] - x_e
        total += DT * (np.sum(q * e * e) + np.sum(r * u[k] * u[k]))
    e = xs[N] - x_e
    return total + float(e @ DESIGN.P @ e)


def omega_xy(x):
    """(A.2)-(A.3): omega_x = dphi - dpsi s(theta),
    omega_y = dtheta c(phi) + dpsi s(phi) c(theta)."""
    phi, theta, _, dphi, dtheta, dpsi = x
    return np.array([dphi - dpsi * math.sin(theta),
                     dtheta * math.cos(phi) + dpsi * math.sin(phi) * math.cos(theta)])


ETA_D = np.array([0.02, -0.03, 0.1])
EPS = DESIGN.eps(ETA_D)
X_E = np.concatenate([ETA_D, np.zeros(3)])
# Inside the terminal set (30): half its radius along a mixed direction.
DIRECTION = np.array([1.0, -0.5, 0.3, -0.2, 0.4, 0.1])
X_INSIDE = X_E + 0.5 * EPS * DIRECTION / math.sqrt(DIRECTION @ DESIGN.S @ DIRECTION)


def test_dimensions_and_bounds():
    assert (OCP.n_w, OCP.n_g) == (9 * N, 8 * N + 1)
    assert OCP.nlp["x"].shape == (OCP.n_w, 1) and OCP.nlp["g"].shape == (OCP.n_g, 1)
    for k in range(N):
        assert np.all(OCP.lbw[OCP.u_index(k)] == -1) and np.all(OCP.ubw[OCP.u_index(k)] == 1)
        lb, ub = OCP.lbw[OCP.x_index(k + 1)], OCP.ubw[OCP.x_index(k + 1)]
        # phi, theta bounded by +-angle_max (scaled to +-1); psi and the rates are free.
        assert list(lb[:2]) == [-1, -1] and list(ub[:2]) == [1, 1]
        assert np.all(np.isinf(lb[2:])) and np.all(np.isinf(ub[2:]))
        rows = slice(8 * k, 8 * k + 8)
        assert list(OCP.lbg[rows]) == [0] * 6 + [-1, -1]
        assert list(OCP.ubg[rows]) == [0] * 6 + [1, 1]
    assert OCP.lbg[-1] == -np.inf and OCP.ubg[-1] == 1
    np.testing.assert_array_equal(OCP.x_scale, [ANGLE_MAX] * 3 + [RATE_MAX] * 3)
    np.testing.assert_array_equal(OCP.u_scale, U_MAX)


def test_pack_unpack_round_trip_and_layout():
    rng = np.random.default_rng(1)
    plan = Plan(rng.uniform(-1, 1, (N, 3)) * U_MAX, rng.uniform(-0.1, 0.1, (N + 1, 6)))
    w = OCP.pack(plan)
    back = OCP.unpack(w, plan.x[0])
    np.testing.assert_allclose(back.u, plan.u, rtol=1e-15)
    np.testing.assert_allclose(back.x, plan.x, rtol=1e-15)
    np.testing.assert_allclose(w[OCP.u_index(2)], plan.u[2] / U_MAX, rtol=1e-15)
    np.testing.assert_allclose(w[OCP.x_index(3)], plan.x[3] / OCP.x_scale, rtol=1e-15)
    with pytest.raises(IndexError):
        OCP.x_index(0)
    with pytest.raises(ValueError):
        OCP.unpack(w[:-1], plan.x[0])


def test_ctc_rollout_from_inside_the_terminal_set_is_feasible_and_its_cost_matches_numpy():
    """The paper's construction: from inside the terminal set the CTC law keeps every
    constraint of (12b)-(12c), so its rollout is a feasible point of the NLP."""
    plan = OCP.ctc_rollout(X_INSIDE, ETA_D)
    xs = numpy_rollout(X_INSIDE, plan.u)
    np.testing.assert_allclose(plan.x, xs, rtol=0, atol=ROUNDING)
    u_ctc = [as_array(MODEL.ctc(x, ETA_D)) for x in xs[:-1]]
    np.testing.assert_allclose(plan.u, np.clip(u_ctc, -U_MAX, U_MAX), rtol=ROUNDING)

    margins = OCP.margins(X_INSIDE, ETA_D, EPS, plan.u)
    assert margins.shape == (7 * N + 1,)
    assert np.max(margins) < 0 and OCP.is_certified(X_INSIDE, ETA_D, EPS, plan.u)

    p = OCP.parameters(X_INSIDE, ETA_D, EPS)
    w = OCP.pack(plan)
    g = as_array(NLP_G(w, p))
    assert np.all(w >= OCP.lbw) and np.all(w <= OCP.ubw)
    assert np.max(np.abs(g[:-1].reshape(N, 8)[:, :6])) < ROUNDING  # dynamics residuals
    assert np.all(g >= OCP.lbg - ROUNDING) and np.all(g <= OCP.ubg + ROUNDING)

    expected = numpy_cost(xs, plan.u, ETA_D)
    assert OCP.cost(X_INSIDE, ETA_D, plan.u) == pytest.approx(expected, rel=ROUNDING)
    assert float(NLP_F(w, p)) * OCP.cost_scale == pytest.approx(expected, rel=ROUNDING)


def test_constraint_values_on_a_hand_made_plan():
    """Rates and the terminal form of g against (A.2)-(A.3) and (30) in numpy, the dynamics
    residual against a numpy rollout, each scaled as ocp.py documents."""
    rng = np.random.default_rng(7)
    x0 = np.array([0.01, -0.02, 0.3, 0.5, -0.4, 1.2])
    u = rng.uniform(-0.5, 0.5, (N, 3)) * U_MAX
    xs = numpy_rollout(x0, u)
    states = xs + rng.normal(0, 1e-3, xs.shape) * np.r_[1, 1, 1, 10, 10, 10]  # off the dynamics
    states[0] = x0
    w = OCP.pack(Plan(u, states))
    g = as_array(NLP_G(w, OCP.parameters(x0, ETA_D, EPS)))
    for k in range(N):
        block = g[8 * k:8 * k + 8]
        residual = (as_array(MODEL.rk4(states[k], u[k])) - states[k + 1]) / OCP.x_scale
        np.testing.assert_allclose(block[:6], residual, rtol=0, atol=ROUNDING)
        np.testing.assert_allclose(block[6:], omega_xy(states[k + 1]) / RATE_MAX, rtol=1e-13)
    e = states[N] - X_E
    assert g[-1] == pytest.approx(e @ DESIGN.S @ e / EPS**2, rel=1e-13)


def test_margins_against_numpy():
    """Each margin is (value / bound - 1) on the nonlinear rollout, in the documented order."""
    rng = np.random.default_rng(11)
    x0 = np.array([0.08, -0.07, 0.3, 1.5, -1.2, 2.0])
    u = rng.uniform(-1.2, 1.2, (N, 3)) * U_MAX
    xs = numpy_rollout(x0, u)
    e = xs[N] - X_E
    expected = np.concatenate([
        (np.abs(xs[1:, :2]) / ANGLE_MAX - 1).ravel(),
        (np.abs([omega_xy(x) for x in xs[1:]]) / RATE_MAX - 1).ravel(),
        (np.abs(u) / U_MAX - 1).ravel(),
        [math.sqrt(e @ DESIGN.S @ e) / EPS - 1]])
    margins = OCP.margins(x0, ETA_D, EPS, u)
    # Margins are differences of O(1) numbers: absolute rounding of ~1e-12.
    np.testing.assert_allclose(margins, expected, rtol=0, atol=ROUNDING)
    assert np.any(margins > 0) and np.any(margins < 0)  # the plan is partly infeasible


@pytest.mark.parametrize("overshoot, certified", [(0.0, True), (0.5e-6, True), (2e-6, False),
                                                  (1e-3, False)])
def test_certification_tolerance_on_the_terminal_radius(overshoot, certified):
    """A feasible plan whose terminal state lies (1 + overshoot) times outside a set radius:
    certified exactly when overshoot <= CERTIFY_TOL (1e-6)."""
    plan = OCP.ctc_rollout(X_INSIDE, ETA_D)
    e = plan.x[-1] - X_E
    eps = math.sqrt(e @ DESIGN.S @ e) / (1 + overshoot)
    margins = OCP.margins(X_INSIDE, ETA_D, eps, plan.u)
    assert margins[-1] == pytest.approx(overshoot, abs=ROUNDING)
    assert np.max(margins[:-1]) < -0.1  # every other constraint is far from active
    assert OCP.is_certified(X_INSIDE, ETA_D, eps, plan.u) is certified


def test_shift_appends_the_saturated_ctc_input_and_its_step():
    plan = OCP.ctc_rollout(X_INSIDE, ETA_D)
    rng = np.random.default_rng(3)
    plan = OCP.rollout_plan(X_INSIDE, plan.u + rng.normal(0, 1e-5, plan.u.shape))
    shifted = OCP.shifted(plan, ETA_D)
    np.testing.assert_array_equal(shifted.u[:-1], plan.u[1:])
    np.testing.assert_array_equal(shifted.x[:-1], plan.x[1:])
    u_app = np.clip(as_array(MODEL.ctc(plan.x[-1], ETA_D)), -U_MAX, U_MAX)
    np.testing.assert_allclose(shifted.u[-1], u_app, rtol=ROUNDING)
    np.testing.assert_allclose(shifted.x[-1], as_array(MODEL.rk4(plan.x[-1], u_app)),
                               rtol=0, atol=ROUNDING)
    # Far from the set point the CTC law saturates: the appended input is clipped.
    far = Plan(plan.u, plan.x + np.r_[0, 0, 0, 0, 0, 300.0])  # yaw rate: J_z K 300 > u_max
    assert np.max(np.abs(OCP.shifted(far, ETA_D).u[-1]) / U_MAX) == pytest.approx(1.0)


@pytest.mark.parametrize("eta_d", [(0, 0, 0), (0.05, -0.01, 1.0), (-0.02, 0.08, 0), (0.09, 0, 0)])
def test_terminal_radius_function_is_design_eps(eta_d):
    assert float(OCP.terminal_radius(eta_d)) == pytest.approx(DESIGN.eps(eta_d), rel=1e-15)
