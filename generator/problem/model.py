"""Symbolic attitude model (CasADi): W (3), the eta_dot-form dynamics (6)/(9), the CTC law
(7)-(8), body rates, and the RK4 discretization with the torque held for one sample.

State x = [phi, theta, psi, dphi, dtheta, dpsi] (docs/method.md §6 item 11), input u = torques
(N m).

With an [actuator] table (a first-order lag T from the commanded torque u to the applied one
tau, tau_dot = (u - tau) / T), the prediction state is x = [eta, eta_dot, tau] (9) and u is
the command (docs/method.md §12). Over a sample with u held the lag's solution is exact,
tau(s) = u + (tau_0 - u) exp(-s / T), and RK4 drives the rigid body with that tau(s) at its
stages' times, as the plant does (simulation/plant.py integrate_sample). The terminal law
is then the lag's backstepping of the CTC law (lag_terminal_law).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import Design

NX, NU = 6, 3  # the measured state (the public API's x) and the torque
NX_LAG = NX + NU  # the prediction state with an [actuator] table: [eta, eta_dot, tau]


def state_size(config: Config) -> int:
    """The prediction state's size: 9 with an [actuator] table, else 6."""
    return NX if config.actuator is None else NX_LAG


def equilibrium(eta_d, nx: int) -> np.ndarray:
    """x_e (10): [eta_d, 0], with the lag [eta_d, 0, 0] (the net torque is zero at rest)."""
    x_e = np.zeros(nx)
    x_e[:3] = np.asarray(eta_d, dtype=float)
    return x_e


def W_matrix(eta):
    """W of (3): omega = W(eta) eta_dot."""
    phi, theta = eta[0], eta[1]
    s, c = ca.sin, ca.cos
    return ca.vertcat(
        ca.horzcat(1, 0, -s(theta)),
        ca.horzcat(0, c(phi), s(phi) * c(theta)),
        ca.horzcat(0, -s(phi), c(phi) * c(theta)),
    )


def W_inverse(eta):
    """W^-1 of (3): eta_dot = W^-1(eta) omega (tan theta as sin theta / cos theta: the sine
    and cosine are needed anyway, a division is cheaper than a tangent)."""
    phi, theta = eta[0], eta[1]
    s, c = ca.sin, ca.cos
    t = lambda angle: s(angle) / c(angle)
    return ca.vertcat(
        ca.horzcat(1, s(phi) * t(theta), c(phi) * t(theta)),
        ca.horzcat(0, c(phi), -s(phi)),
        ca.horzcat(0, s(phi) / c(theta), c(phi) / c(theta)),
    )


def W_dot(eta, eta_dot):
    """Time derivative of W along eta_dot."""
    W = W_matrix(eta)
    return ca.reshape(ca.jtimes(ca.vec(W), eta, eta_dot), 3, 3)


def ctc_bias(J, eta, eta_dot):
    """J W_dot eta_dot + omega x (J omega), the terms of (6) that are not J W eta_ddot."""
    omega = ca.mtimes(W_matrix(eta), eta_dot)
    return ca.mtimes(J, ca.mtimes(W_dot(eta, eta_dot), eta_dot)) + ca.cross(omega, ca.mtimes(J, omega))


def eta_ddot_body_form(inertia, eta, eta_dot, u):
    """(9) again, through the body rates omega = W eta_dot (J diagonal): with
    rho = J^-1 (u - omega x J omega) - W_dot eta_dot (= W eta_ddot),
        psi'' = (sin phi rho_y + cos phi rho_z) / cos theta,
        theta'' = cos phi rho_y - sin phi rho_z,   phi'' = rho_x + sin theta psi''
    (the rows of W^-1). The same function as the eta_dot form in fewer operations, and so are
    its derivatives: the stage functions differentiate this one (stage_functions.py)."""
    Jx, Jy, Jz = (float(j) for j in inertia)
    phi, theta = eta[0], eta[1]
    p, q, r = eta_dot[0], eta_dot[1], eta_dot[2]
    s_phi, c_phi, s_theta, c_theta = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta)
    omega_x = p - s_theta * r
    omega_y = c_phi * q + s_phi * c_theta * r
    omega_z = -s_phi * q + c_phi * c_theta * r
    qr = q * r
    w_dot_eta_dot = (-c_theta * qr, p * omega_z - s_phi * s_theta * qr,
                     -p * omega_y - c_phi * s_theta * qr)
    rho_x = u[0] / Jx - (Jz - Jy) / Jx * omega_y * omega_z - w_dot_eta_dot[0]
    rho_y = u[1] / Jy - (Jx - Jz) / Jy * omega_z * omega_x - w_dot_eta_dot[1]
    rho_z = u[2] / Jz - (Jy - Jx) / Jz * omega_x * omega_y - w_dot_eta_dot[2]
    psi_ddot = (s_phi * rho_y + c_phi * rho_z) / c_theta
    return ca.vertcat(rho_x + s_theta * psi_ddot, c_phi * rho_y - s_phi * rho_z, psi_ddot)


@dataclass(frozen=True)
class Model:
    """CasADi functions of one vehicle, with its numbers baked in."""

    dynamics: ca.Function  # (x, u) -> x_dot, (9)
    dynamics_body_form: ca.Function  # the same through omega (eta_ddot_body_form)
    ctc: ca.Function  # (x, eta_d) -> u_CTC, (7)-(8) with mu = K (x - x_e)
    ctc_terms: ca.Function  # x -> (W, b): u = J W mu + b imposes eta_ddot = mu, (6)
    rk4: ca.Function  # (x, u) -> x+, one sample with u held
    rk4_jacobians: ca.Function  # (x, u) -> (x+, dx+/dx, dx+/du)
    body_rates: ca.Function  # x -> omega = W eta_dot
    rate_constraint: ca.Function  # x -> ([omega_x, omega_y], their Jacobian 2x6), (4)
    eta_dot_from_rates: ca.Function  # (eta, omega) -> eta_dot = W^-1 omega
    sample_time: float
    nx: int = NX  # the prediction state's size: NX, or NX_LAG with an [actuator] table


def _rate_functions(x, eta, eta_dot, eta_d):
    """The body rates omega = W(eta) eta_dot of a state x, the constrained ones (omega_x,
    omega_y) with their Jacobian, and eta_dot from measured body rates (1), (3)."""
    omega_of_x = ca.mtimes(W_matrix(eta), eta_dot)
    body_rates = ca.Function("body_rates", [x], [omega_of_x], ["x"], ["omega"])
    omega_xy = omega_of_x[:2]
    rate_constraint = ca.Function("rate_constraint", [x],
                                  [omega_xy, ca.jacobian(omega_xy, x)],
                                  ["x"], ["omega_xy", "jacobian"])
    omega = ca.SX.sym("omega", 3)
    eta_dot_from_rates = ca.Function("eta_dot_from_rates", [eta_d, omega],
                                     [ca.mtimes(W_inverse(eta_d), omega)],
                                     ["eta", "omega"], ["eta_dot"])
    return body_rates, rate_constraint, eta_dot_from_rates


def build_model(config: Config, design: Design) -> Model:
    if config.actuator is not None:
        return _build_lag_model(config, design)
    J = ca.diag(ca.DM(list(config.vehicle.inertia)))
    J_inv = ca.diag(ca.DM([1.0 / j for j in config.vehicle.inertia]))
    delta = config.controller.sample_time

    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    eta_d = ca.SX.sym("eta_d", 3)
    eta, eta_dot = x[:3], x[3:]

    # (6) solved for eta_ddot: J W eta_ddot = u - J W_dot eta_dot - omega x (J omega).
    eta_ddot = ca.mtimes(W_inverse(eta), ca.mtimes(J_inv, u - ctc_bias(J, eta, eta_dot)))
    x_dot = ca.vertcat(eta_dot, eta_ddot)
    dynamics = ca.Function("dynamics", [x, u], [x_dot], ["x", "u"], ["x_dot"])
    dynamics_body_form = ca.Function(
        "dynamics_body_form", [x, u],
        [ca.vertcat(eta_dot, eta_ddot_body_form(config.vehicle.inertia, eta, eta_dot, u))],
        ["x", "u"], ["x_dot"])

    # (7)-(8) for a step reference: mu = K_eta e_eta + K_deta e_deta = K (x - x_e).
    x_e = ca.vertcat(eta_d, ca.DM.zeros(3))
    mu = ca.mtimes(ca.DM(design.K), x - x_e)
    u_ctc = ca.mtimes(J, ca.mtimes(W_matrix(eta), mu)) + ctc_bias(J, eta, eta_dot)
    ctc = ca.Function("ctc", [x, eta_d], [u_ctc], ["x", "eta_d"], ["u"])
    ctc_terms = ca.Function("ctc_terms", [x], [W_matrix(eta), ctc_bias(J, eta, eta_dot)],
                            ["x"], ["W", "b"])

    k1 = dynamics(x, u)
    k2 = dynamics(x + 0.5 * delta * k1, u)
    k3 = dynamics(x + 0.5 * delta * k2, u)
    k4 = dynamics(x + delta * k3, u)
    x_next = x + delta / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    rk4 = ca.Function("rk4", [x, u], [x_next], ["x", "u"], ["x_next"])
    rk4_jacobians = ca.Function(
        "rk4_jacobians", [x, u],
        [x_next, ca.jacobian(x_next, x), ca.jacobian(x_next, u)],
        ["x", "u"], ["x_next", "A", "B"])

    body_rates, rate_constraint, eta_dot_from_rates = _rate_functions(x, eta, eta_dot, eta_d)
    return Model(dynamics, dynamics_body_form, ctc, ctc_terms, rk4, rk4_jacobians, body_rates,
                 rate_constraint, eta_dot_from_rates, delta)


def _rigid_body(config: Config):
    """(x6, tau) -> [eta_dot, eta_ddot] of (6) solved for eta_ddot, as build_model's."""
    J = ca.diag(ca.DM(list(config.vehicle.inertia)))
    J_inv = ca.diag(ca.DM([1.0 / j for j in config.vehicle.inertia]))

    x6, tau = ca.SX.sym("x", NX), ca.SX.sym("tau", NU)
    eta, eta_dot = x6[:3], x6[3:]
    eta_ddot = ca.mtimes(W_inverse(eta), ca.mtimes(J_inv, tau - ctc_bias(J, eta, eta_dot)))
    f = ca.Function("rigid_body", [x6, tau], [ca.vertcat(eta_dot, eta_ddot)])
    return f, J


def lag_terminal_law(config: Config, design: Design, x, eta_d, f, J):
    """The CTC law (7)-(8) extended through the lag by backstepping (docs/method.md §12.2):
    with tau_c(x6) the CTC torque and z = tau - tau_c the torque's error, the command
        u = tau + T tau_c_dot + (tau_c - tau) = tau_c + T tau_c_dot
    makes tau_dot = tau_c_dot - z / T, so z_dot = -z / T (the error decays at the motor's own
    rate) and, where z = 0, the CTC loop e_dot = A_K e of the paper. tau_c_dot is the
    derivative of tau_c along the rigid body driven by the applied tau (exact, by CasADi)."""
    T = ca.DM(list(config.actuator.time_constant))
    x6, tau = x[:NX], x[NX:]
    eta, eta_dot = x6[:3], x6[3:]
    x_e = ca.vertcat(eta_d, ca.DM.zeros(3))
    mu = ca.mtimes(ca.DM(design.K), x6 - x_e)
    tau_c = ca.mtimes(J, ca.mtimes(W_matrix(eta), mu)) + ctc_bias(J, eta, eta_dot)
    tau_c_dot = ca.mtimes(ca.jacobian(tau_c, x6), f(x6, tau))
    return tau_c + T * tau_c_dot


def _build_lag_model(config: Config, design: Design) -> Model:
    """The model of build_model with the lag in the state (the module's docstring)."""
    f, J = _rigid_body(config)
    delta = config.controller.sample_time
    T = [float(t) for t in config.actuator.time_constant]
    x = ca.SX.sym("x", NX_LAG)
    u = ca.SX.sym("u", NU)
    eta_d = ca.SX.sym("eta_d", 3)
    x6, tau = x[:NX], x[NX:]
    eta, eta_dot = x6[:3], x6[3:]

    x_dot = ca.vertcat(f(x6, tau), (u - tau) / ca.DM(T))
    dynamics = ca.Function("dynamics", [x, u], [x_dot], ["x", "u"], ["x_dot"])
    body_form = ca.vertcat(eta_dot, eta_ddot_body_form(config.vehicle.inertia, eta, eta_dot,
                                                       tau), (u - tau) / ca.DM(T))
    dynamics_body_form = ca.Function("dynamics_body_form", [x, u], [body_form],
                                     ["x", "u"], ["x_dot"])

    def applied(s):  # the lag's exact response at time s into the sample
        return ca.vertcat(*[u[i] + (tau[i] - u[i]) * np.exp(-s / T[i]) for i in range(NU)])

    tau_mid, tau_end = applied(0.5 * delta), applied(delta)
    k1 = f(x6, tau)
    k2 = f(x6 + 0.5 * delta * k1, tau_mid)
    k3 = f(x6 + 0.5 * delta * k2, tau_mid)
    k4 = f(x6 + delta * k3, tau_end)
    x_next = ca.vertcat(x6 + delta / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), tau_end)
    rk4 = ca.Function("rk4", [x, u], [x_next], ["x", "u"], ["x_next"])
    rk4_jacobians = ca.Function(
        "rk4_jacobians", [x, u],
        [x_next, ca.jacobian(x_next, x), ca.jacobian(x_next, u)],
        ["x", "u"], ["x_next", "A", "B"])

    law = lag_terminal_law(config, design, x, eta_d, f, J)
    ctc = ca.Function("ctc", [x, eta_d], [law], ["x", "eta_d"], ["u"])
    # The fallback law's inversion (6) of the rigid body: on the rigid-body state x[:6].
    rigid = ca.SX.sym("x", NX)
    ctc_terms = ca.Function("ctc_terms", [rigid],
                            [W_matrix(rigid[:3]), ctc_bias(J, rigid[:3], rigid[3:])],
                            ["x"], ["W", "b"])
    body_rates, rate_constraint, eta_dot_from_rates = _rate_functions(x, eta, eta_dot, eta_d)
    model = Model(dynamics, dynamics_body_form, ctc, ctc_terms, rk4, rk4_jacobians, body_rates,
                  rate_constraint, eta_dot_from_rates, delta, NX_LAG)
    return _with_the_generated_rk4(model, x, u)


def _with_the_generated_rk4(model: Model, x, u) -> Model:
    """The lag's model with the RK4 step and its Jacobians of the generated C (the body-rate
    form, forward sensitivities through the stages: rk4_sensitivities.py), the same step as
    above up to rounding. The lag's QP is stiff (docs/method.md §12.4): python-rti forms it
    with the C's own operations (controllers/lag_qp.py), and a prediction rounded otherwise
    would reach the QP as noise amplified by its conditioning."""
    from attitude_nmpc.problem import rk4_sensitivities  # it builds on this module
    x_next, A, B, _, _ = rk4_sensitivities.rk4_jacobians(model, np.ones(NU))(x, u)
    return replace(model,
                   rk4=ca.Function("rk4", [x, u], [x_next], ["x", "u"], ["x_next"]),
                   rk4_jacobians=ca.Function("rk4_jacobians", [x, u], [x_next, A, B],
                                             ["x", "u"], ["x_next", "A", "B"]))


def as_array(dm) -> np.ndarray:
    """A CasADi DM as a flat (vector) or 2-D numpy array."""
    a = np.array(dm, dtype=float)
    return a.ravel() if a.ndim == 2 and 1 in a.shape and a.shape[1] == 1 else a
