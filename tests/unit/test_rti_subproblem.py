"""The condensed RTI subproblem against direct evaluations on the linearized and the
nonlinear model."""
import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design as run_design
from attitude_nmpc.problem.model import build_model
from attitude_nmpc.problem.plan_check import plan_cost, rollout
from attitude_nmpc.problem.subproblem import SubproblemData, feedback_qp, linearize

from helpers.paths import PAPER_TOML


@pytest.fixture(scope="module")
def setup():
    config = load_config(PAPER_TOML)
    design = run_design(config)
    model = build_model(config, design)
    data = SubproblemData.from_design(config, design)
    rng = np.random.default_rng(7)
    x_lin = np.array([0.03, -0.02, 0.2, 0.3, -0.2, 0.5])
    plan = rng.uniform(-0.3, 0.3, (data.N, 3)) * data.u_max
    lin = linearize(model, data, x_lin, plan)
    return config, design, model, data, lin, plan, rng


def linear_states(lin, z, dx0):
    return np.array([lin.x_bar[k] + lin.G[k] @ (z - lin.z_bar) + lin.E[k] @ dx0
                     for k in range(len(lin.x_bar))])


def test_sensitivities_match_finite_differences(setup):
    _, _, model, data, lin, plan, rng = setup
    # Central differences of the RK4 rollout: truncation O(h^2) ~ 1e-12 relative at h = 1e-6,
    # rounding ~ 1e-16 / 1e-6 = 1e-10 relative: compare to 1e-7 of the entries' scale.
    h = 1e-6
    for j in range(data.nz):
        dz = np.zeros(data.nz)
        dz[j] = h
        up = rollout(model, lin.x_lin, (lin.z_bar + dz).reshape(-1, 3) * data.u_max)
        dn = rollout(model, lin.x_lin, (lin.z_bar - dz).reshape(-1, 3) * data.u_max)
        fd = (up - dn) / (2 * h)
        np.testing.assert_allclose(lin.G[:, :, j], fd, atol=1e-7 * np.abs(lin.G).max())
    for i in range(6):
        dx = np.zeros(6)
        dx[i] = h
        fd = (rollout(model, lin.x_lin + dx, plan) - rollout(model, lin.x_lin - dx, plan)) / (2 * h)
        np.testing.assert_allclose(lin.E[:, :, i], fd, atol=1e-7 * np.abs(lin.E).max())


def test_qp_cost_is_the_discretized_cost_on_linear_states(setup):
    config, design, _, data, lin, _, rng = setup
    x = lin.x_lin + np.array([1e-3, -2e-3, 1e-3, 1e-2, 2e-2, -1e-2])
    eta_d = np.array([0.02, -0.01, 0.1])
    sub = feedback_qp(data, lin, x, eta_d, design.eps(eta_d))
    delta = config.controller.sample_time

    def direct(z):
        return plan_cost(design, linear_states(lin, z, x - lin.x_lin),
                         z.reshape(-1, 3) * data.u_max, eta_d)

    def qp(z):
        return delta * (0.5 * z @ sub.H @ z + sub.g @ z)

    z1, z2 = rng.uniform(-1, 1, (2, data.nz))
    # Both are the same quadratic up to a constant: differences agree to rounding (1e-12
    # relative to the cost, whose terms are O(1e-3)).
    assert qp(z1) - qp(z2) == pytest.approx(direct(z1) - direct(z2), rel=1e-9, abs=1e-15)


def test_rows_and_ellipsoid_are_the_scaled_linearized_constraints(setup):
    config, design, model, data, lin, _, rng = setup
    x = lin.x_lin + np.array([-1e-3, 1e-3, 0.0, 5e-3, 0.0, 1e-2])
    eta_d = np.array([-0.03, 0.01, 0.0])
    eps = design.eps(eta_d)
    sub = feedback_qp(data, lin, x, eta_d, eps)
    z = rng.uniform(-1, 1, data.nz)
    xs = linear_states(lin, z, x - lin.x_lin)
    tight = 1 - data.state_backoff
    rows = sub.A @ z
    for k in range(1, data.N + 1):
        r = 4 * (k - 1)
        for i in range(2):  # angle rows: (x_k,i / angle_max) in [-tight, tight]
            assert rows[r + i] - sub.ubA[r + i] == pytest.approx(
                xs[k][i] / data.angle_max - tight, abs=1e-12)
            assert rows[r + i] - sub.lbA[r + i] == pytest.approx(
                xs[k][i] / data.angle_max + tight, abs=1e-12)
        # Rate rows: the first-order expansion of omega about x_bar_k.
        w, dw = model.rate_constraint(lin.x_bar[k])
        w_lin = np.array(w).ravel() + np.array(dw) @ (xs[k] - lin.x_bar[k])
        for i in range(2):
            assert rows[r + 2 + i] - sub.ubA[r + 2 + i] == pytest.approx(
                w_lin[i] / data.rate_max - tight, abs=1e-12)
    e_N = xs[-1] - np.concatenate([eta_d, np.zeros(3)])
    ellipsoid = np.sum((sub.Lq @ z + sub.cq) ** 2)
    assert ellipsoid == pytest.approx(e_N @ design.S @ e_N / (eps**2 * (1 - data.terminal_backoff)), rel=1e-10)
