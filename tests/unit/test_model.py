"""The CasADi model: W (3), feedback linearization by the CTC law (7)-(8), the eta_dot-form
dynamics (9) against the Newton-Euler form (1)-(2), and the RK4 Jacobians."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import W_inverse, W_matrix, build_model

from helpers import crazyflie
from helpers.paths import EXAMPLES

LIMIT = math.radians(80.0)  # random attitudes up to 80 deg, away from the pitch singularity


def random_states(rng, n):
    """Attitudes up to 80 deg, any yaw, angle rates up to 3 rad/s."""
    eta = np.column_stack([rng.uniform(-LIMIT, LIMIT, (n, 2)), rng.uniform(-math.pi,
                                                                              math.pi, n)])
    return np.column_stack([eta, rng.uniform(-3.0, 3.0, (n, 3))])


@pytest.fixture(scope="module", params=["paper.toml", "crazyflie.toml without the lag"])
def vehicle(request):
    """The 6-state model of two vehicles (crazyflie.toml's lag: tests/unit/test_lag_model.py)."""
    config = (load_config(EXAMPLES / request.param) if request.param == "paper.toml"
              else crazyflie.without_lag())
    d = design(config)
    return config, d, build_model(config, d)


def test_W_times_W_inverse_is_identity():
    rng = np.random.default_rng(1)
    for eta in random_states(rng, 200)[:, :3]:
        product = np.array(W_matrix(ca.DM(eta)) @ W_inverse(ca.DM(eta)))
        # |W^-1| <= 1 / cos(80 deg) = 5.8: round-off of the product about 1e-15.
        np.testing.assert_allclose(product, np.eye(3), rtol=0, atol=1e-13)


def test_ctc_linearizes_the_dynamics(vehicle):
    config, d, model = vehicle
    rng = np.random.default_rng(2)
    for x in random_states(rng, 200):
        eta_d = rng.uniform(-0.3, 0.3, 3)
        u = model.ctc(x, eta_d)
        eta_ddot = np.array(model.dynamics(x, u)).ravel()[3:]
        mu = d.K @ (x - np.concatenate([eta_d, np.zeros(3)]))
        # eta_ddot = mu exactly, up to the round-off of u - bias (terms ~ J |eta_dot|^2).
        np.testing.assert_allclose(eta_ddot, mu, rtol=0, atol=1e-12)


def newton_euler(inertia, eta, omega, u):
    """(1)-(2) in the body rates, written independently of the package: (eta_dot, omega_dot)."""
    phi, theta = eta[0], eta[1]
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    W_inv = np.array([[1, sp * st / ct, cp * st / ct],
                      [0, cp, -sp],
                      [0, sp / ct, cp / ct]])
    J = np.diag(inertia)
    eta_dot = W_inv @ omega
    omega_dot = np.linalg.solve(J, -np.cross(omega, J @ omega) + u)
    return eta_dot, omega_dot


def W_and_derivative(eta, eta_dot):
    """W of (3) and its time derivative, differentiated by hand."""
    phi, theta = eta[0], eta[1]
    dphi, dtheta = eta_dot[0], eta_dot[1]
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    W = np.array([[1, 0, -st], [0, cp, sp * ct], [0, -sp, cp * ct]])
    W_dot = np.array([[0, 0, -ct * dtheta],
                      [0, -sp * dphi, cp * ct * dphi - sp * st * dtheta],
                      [0, -cp * dphi, -sp * ct * dphi - cp * st * dtheta]])
    return W, W_dot


def test_eta_dot_form_agrees_with_newton_euler(vehicle):
    config, d, model = vehicle
    inertia = np.array(config.vehicle.inertia)
    torque_max = np.array(config.constraints.torque_max)
    rng = np.random.default_rng(3)
    for state in random_states(rng, 200):
        eta, omega = state[:3], state[3:]
        u = rng.uniform(-1, 1, 3) * torque_max
        eta_dot, omega_dot = newton_euler(inertia, eta, omega, u)
        x_dot = np.array(model.dynamics(np.concatenate([eta, eta_dot]), u)).ravel()
        np.testing.assert_allclose(x_dot[:3], eta_dot, rtol=1e-14, atol=1e-14)
        # omega = W eta_dot, so omega_dot = W_dot eta_dot + W eta_ddot.
        W, W_dot = W_and_derivative(eta, eta_dot)
        # Terms up to |u| / J ~ 300 rad/s^2: double round-off of a few operations ~1e-13.
        np.testing.assert_allclose(W_dot @ eta_dot + W @ x_dot[3:], omega_dot, rtol=1e-12,
                                   atol=1e-12)


def test_the_body_form_is_the_same_dynamics(vehicle):
    """dynamics_body_form: (9) through omega, the same function as dynamics (rounding)."""
    config, d, model = vehicle
    torque_max = np.array(config.constraints.torque_max)
    rng = np.random.default_rng(5)
    for x in random_states(rng, 200):
        u = rng.uniform(-1, 1, 3) * torque_max
        ours = np.array(model.dynamics_body_form(x, u)).ravel()
        theirs = np.array(model.dynamics(x, u)).ravel()
        np.testing.assert_array_equal(ours[:3], x[3:])
        # some twenty rounded operations on terms up to |u| / J ~ 300 rad/s^2
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-14 * np.abs(theirs).max())


def test_body_rates_and_back(vehicle):
    config, d, model = vehicle
    rng = np.random.default_rng(4)
    for x in random_states(rng, 50):
        omega = np.array(model.body_rates(x)).ravel()
        W, _ = W_and_derivative(x[:3], x[3:])
        np.testing.assert_allclose(omega, W @ x[3:], rtol=0, atol=1e-14)
        eta_dot = np.array(model.eta_dot_from_rates(x[:3], omega)).ravel()
        np.testing.assert_allclose(eta_dot, x[3:], rtol=0, atol=1e-12)


def test_rk4_jacobians_against_finite_differences(vehicle):
    config, d, model = vehicle
    torque_max = np.array(config.constraints.torque_max)
    rng = np.random.default_rng(5)
    # Central differences: truncation h^2 |f'''| / 6 and round-off 1e-16 |x+| / h. Steps of
    # 1e-6 in the state (O(0.1 - 1)) and 1e-6 u_max in the torque give errors up to about
    # 1e-9 relative to the largest entry (measured), and 1e-7 leaves two decades.
    hx, hu = 1e-6, 1e-6 * torque_max
    for _ in range(20):
        x = random_states(rng, 1)[0] * 0.5
        u = rng.uniform(-1, 1, 3) * torque_max
        x_next, A, B = (np.array(v) for v in model.rk4_jacobians(x, u))
        np.testing.assert_array_equal(x_next.ravel(), np.array(model.rk4(x, u)).ravel())
        A_fd = np.column_stack([
            (np.array(model.rk4(x + hx * e, u)) - np.array(model.rk4(x - hx * e, u))).ravel()
            / (2 * hx) for e in np.eye(6)])
        B_fd = np.column_stack([
            (np.array(model.rk4(x, u + h * e)) - np.array(model.rk4(x, u - h * e))).ravel()
            / (2 * h) for e, h in zip(np.eye(3), hu)])
        np.testing.assert_allclose(A, A_fd, rtol=1e-7, atol=1e-7 * np.max(np.abs(A)))
        np.testing.assert_allclose(B, B_fd, rtol=1e-7, atol=1e-7 * np.max(np.abs(B)))

