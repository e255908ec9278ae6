"""The RK4 step of the generated C with its Jacobians, by forward sensitivities through the
four stages (codegen/stage_functions.py emits it; with an [actuator] table the lag's
python-rti model steps with it too, model._with_the_generated_rk4).

`rk4_jacobians(model, u_max)`: one RK4 step x+ = Phi(x, u) (u held for delta) with
A = dx+/dx and Bu = (dx+/du) diag(u_max) (and, sharing the step's sines and cosines of x,
model.rate_constraint at x), by forward sensitivities through the four stages
instead of CasADi's jacobian of the whole RK4 expression. With S = d(stage state)/d(x, u)
(6 x 9) and the dynamics' Jacobian [F_x F_u] at each stage,

    k_i = f(s_i, u),   dk_i = F_x(s_i, u) S_i + F_u(s_i, u) E,   E = d u / d(x, u) = [0 I],
    S_1 = [I 0],  S_2 = S_1 + delta/2 dk_1,  S_3 = S_1 + delta/2 dk_2,  S_4 = S_1 + delta dk_3,
    [A B] = S_1 + delta/6 (dk_1 + 2 dk_2 + 2 dk_3 + dk_4),

the chain rule through the RK4 formula term by term, so A and B equal model.rk4_jacobians'
up to rounding. f, F_x and F_u are those of model.dynamics_body_form, the same function as
model.dynamics in fewer operations (188 instead of 319 for f, F_x and F_u on the paper's
vehicle), so x+ is model.rk4's up to rounding too. F_x is sparse: its upper half
is [0 I] (eta' = eta_dot) and the yaw psi appears nowhere, so only a 3 x 5 block and the
3 x 3 F_u are computed; the SX graph keeps the structural zeros out of the products.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from attitude_nmpc.problem.model import NU, NX, Model


def rk4_jacobians(model: Model, u_max) -> ca.Function:
    """(x, u) -> (x_next, A, Bu, omega_xy, Omega): model.rk4_jacobians with B scaled by
    diag(u_max), and model.rate_constraint(x)."""
    if model.nx != NX:
        return _lag_rk4_jacobians(model, u_max)
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    delta = model.sample_time
    x_dot = model.dynamics_body_form(x, u)
    dynamics_and_jacobians = ca.Function(
        "dynamics_and_jacobians", [x, u],
        [x_dot, ca.jacobian(x_dot, x), ca.jacobian(x_dot, u)])
    S_1 = ca.horzcat(ca.SX.eye(NX), ca.SX.zeros(NX, NU))
    E = ca.horzcat(ca.SX.zeros(NU, NX), ca.SX.eye(NU))

    def stage(state, S):
        k, F_x, F_u = dynamics_and_jacobians(state, u)
        return k, ca.mtimes(F_x, S) + ca.mtimes(F_u, E)

    k1, dk1 = stage(x, S_1)
    k2, dk2 = stage(x + delta / 2 * k1, S_1 + delta / 2 * dk1)
    k3, dk3 = stage(x + delta / 2 * k2, S_1 + delta / 2 * dk2)
    k4, dk4 = stage(x + delta * k3, S_1 + delta * dk3)
    x_next = x + delta / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    AB = S_1 + delta / 6.0 * (dk1 + 2 * dk2 + 2 * dk3 + dk4)
    Bu = ca.mtimes(AB[:, NX:], ca.diag(ca.DM(list(np.asarray(u_max, dtype=float)))))
    omega_xy, Omega = model.rate_constraint(x)
    return ca.Function("rk4_jacobians", [x, u], [x_next, AB[:, :NX], Bu, omega_xy, Omega],
                       ["x", "u"], ["x_next", "A", "Bu", "omega_xy", "Omega"])


def _lag_rk4_jacobians(model: Model, u_max) -> ca.Function:
    """rk4_jacobians with the lag in the state (model.py): the same forward sensitivities for
    the rigid body s = x[:6], whose stages see the lag's exact torque tau(c delta) = a_c tau +
    (1 - a_c) u, a_c = exp(-c delta / T) (c = 0, 1/2, 1), with d tau(c delta) / d(x, u) =
    [0, diag(a_c), diag(1 - a_c)]; the torque's own rows are that at c = 1."""
    nx = model.nx
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", NU)
    delta = model.sample_time
    T = _lag_time_constants(model)
    rigid, tau = x[:NX], x[NX:]
    stage_state = ca.SX.sym("s", nx)
    x_dot = model.dynamics_body_form(stage_state, u)[:NX]
    dynamics_and_jacobians = ca.Function(
        "dynamics_and_jacobians", [stage_state, u],
        [x_dot, ca.jacobian(x_dot, stage_state[:NX]), ca.jacobian(x_dot, stage_state[NX:])])
    S_1 = ca.horzcat(ca.SX.eye(NX), ca.SX.zeros(NX, NU + NU))

    def applied(c):
        a = ca.DM([float(np.exp(-c * delta / t)) for t in T])
        value = a * tau + (1 - a) * u
        sensitivity = ca.horzcat(ca.SX.zeros(NU, NX), ca.diag(a), ca.diag(1 - a))
        return value, sensitivity

    def stage(state, S, c):
        torque, E = applied(c)
        k, F_x, F_tau = dynamics_and_jacobians(ca.vertcat(state, torque), u)
        return k, ca.mtimes(F_x, S) + ca.mtimes(F_tau, E)

    k1, dk1 = stage(rigid, S_1, 0.0)
    k2, dk2 = stage(rigid + delta / 2 * k1, S_1 + delta / 2 * dk1, 0.5)
    k3, dk3 = stage(rigid + delta / 2 * k2, S_1 + delta / 2 * dk2, 0.5)
    k4, dk4 = stage(rigid + delta * k3, S_1 + delta * dk3, 1.0)
    tau_next, tau_sensitivity = applied(1.0)
    x_next = ca.vertcat(rigid + delta / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), tau_next)
    AB = ca.vertcat(S_1 + delta / 6.0 * (dk1 + 2 * dk2 + 2 * dk3 + dk4), tau_sensitivity)
    Bu = ca.mtimes(AB[:, nx:], ca.diag(ca.DM(list(np.asarray(u_max, dtype=float)))))
    omega_xy, Omega = model.rate_constraint(x)
    return ca.Function("rk4_jacobians", [x, u], [x_next, AB[:, :nx], Bu, omega_xy, Omega],
                       ["x", "u"], ["x_next", "A", "Bu", "omega_xy", "Omega"])


def _lag_time_constants(model: Model) -> list[float]:
    """T per axis, read back from the model's torque rows (u - tau) / T at tau = 0, u = 1."""
    rates = model.dynamics(ca.DM.zeros(model.nx), ca.DM.ones(NU))
    return [1.0 / float(rates[NX + i]) for i in range(NU)]
