"""CasADi stage functions shaped for code generation: the same maths as model.py, arranged
so that the generated C does less work per stage.

`rk4_jacobians(model)`: one RK4 step x+ = Phi(x, u) (u held for delta) with A = dx+/dx and
B = dx+/du, by forward sensitivities through the four stages instead of CasADi's jacobian
of the whole RK4 expression. With S = d(stage state)/d(x, u) (6 x 9) and the dynamics'
Jacobian [F_x F_u] at each stage,

    k_i = f(s_i, u),   dk_i = F_x(s_i, u) S_i + F_u(s_i, u) E,   E = d u / d(x, u) = [0 I],
    S_1 = [I 0],  S_2 = S_1 + delta/2 dk_1,  S_3 = S_1 + delta/2 dk_2,  S_4 = S_1 + delta dk_3,
    [A B] = S_1 + delta/6 (dk_1 + 2 dk_2 + 2 dk_3 + dk_4),

the chain rule through the RK4 formula term by term, so A and B equal model.rk4_jacobians'
up to rounding. F_x is sparse: its upper half is [0 I] (eta' = eta_dot) and the yaw psi
appears nowhere, so that only a 3 x 5 block and the 3 x 3 F_u are computed; the SX graph
keeps the structural zeros out of the products. About 2 400 operations instead of 4 000.
"""
from __future__ import annotations

import casadi as ca

from .model import NU, NX, Model


def rk4_jacobians(model: Model) -> ca.Function:
    """(x, u) -> (x_next, A, B), outputs as model.rk4_jacobians."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    delta = model.sample_time
    x_dot = model.dynamics(x, u)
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
    return ca.Function("rk4_jacobians", [x, u], [x_next, AB[:, :NX], AB[:, NX:]],
                       ["x", "u"], ["x_next", "A", "B"])
