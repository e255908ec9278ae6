"""Offline design of the paper's Procedure 1: C, M, eps_max, L, K, R*, and the terminal weight P.

With a [disturbance] table (an unknown constant body torque d, |d_i| <= d_max,i), the terminal
ingredients are those of the offset-free controller. At the set point the equilibrium torque
is u_e = -d_hat, the CTC terminal law is u_CTC(x) - d_hat, and the stage cost penalizes
u - u_e = u_CTC(x). With d_hat = d the terminal closed loop is then the nominal CTC loop, with
the same stage cost, and only its admissibility changes: |u_CTC,i(x) - d_hat,i| <= u_max,i for
every |d_hat,i| <= d_max,i needs |u_CTC,i(x)| <= u_max,i - d_max,i. So Procedure 1 runs on the
torque left for control, u_max - d_max: eps_max (20), hence L (23), R* (38) and the
continuous and discrete P shrink with it, so does the radius (33) where eps_max binds, and C2
(15) is checked against it.
The estimation transient (d_hat != d) is not covered by these certificates. The estimator of
d_hat is designed on the prediction model in design/estimator.py.

Equation numbers are the paper's; docs/method.md gives the method, §6 its corrections.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.lag_terminal import lag_terminal, terminal_map
from attitude_nmpc.design.lyapunov import axis_lyapunov


# Stage weight inflation in the discrete Lyapunov equation (docs/method.md §7): the torque,
# not mu, is held over a sample, which the double-integrator model of the sampled CTC loop
# ignores.
# 1 % covers that O(delta^2) gap; the sampled decrease certificate checks that it does.
DISCRETE_STAGE_INFLATION = 0.01


@dataclass(frozen=True)
class Design:
    """Everything Procedure 1 computes, in SI units."""

    C: np.ndarray  # (18), 3
    M: np.ndarray  # (19), 3
    eps_max: float  # (20)
    L: float  # (23) with eps = eps_max
    K: np.ndarray  # (29), 3x6
    A_K: np.ndarray  # CTC closed loop e' = A_K e, 6x6
    S: np.ndarray  # I + K^T K, the shape of the terminal set (30)
    Q: np.ndarray  # 6x6
    R: np.ndarray  # 3x3
    R_star: np.ndarray  # (38), 6x6
    P_continuous: np.ndarray  # (37)
    # docs/method.md §7: A_d^T P A_d - P + (1 + inflation) delta (Q + R*) = 0
    P_discrete: np.ndarray
    terminal_weight: str  # which P the controller uses
    terminal_weight_scale: float  # the controller's weight is this multiple of it (>= 1)
    eps_rate_bound: float  # omega_max / sqrt(1 + sin^2 phi_max), third term of (33)
    angle_max: float  # rad
    sample_time: float
    # The torque box of Procedure 1: torque_max, less disturbance.torque_max with the table.
    control_torque_max: np.ndarray
    # with a [disturbance] table: the observer of design/estimator.py (api.design sets it)
    estimator: object | None = None
    # with an [actuator] table: the lag's terminal ingredients (lag_terminal.py); then A_K,
    # S, Q, R_star and both P are its 9 x 9 ones and eps_max its torque term
    lag: object | None = None

    @property
    def P(self) -> np.ndarray:
        """The terminal weight of the controller (11)."""
        return self.terminal_weight_scale * self.unscaled_P(self.terminal_weight)

    def unscaled_P(self, weight: str) -> np.ndarray:
        """P of the terminal weight "continuous" (37) or "discrete" (docs/method.md §7)."""
        return self.P_continuous if weight == "continuous" else self.P_discrete

    def eps(self, eta_d) -> float:
        """Terminal set radius for the set point eta_d, per (33). Negative: no terminal set."""
        phi_d, theta_d = float(eta_d[0]), float(eta_d[1])
        angle_room = self.angle_max - max(abs(phi_d), abs(theta_d))
        return min(self.eps_max, angle_room, self.eps_rate_bound)

    def terminal_map(self, eta_d) -> np.ndarray | None:
        """With the lag: D(eta_d), the terminal set and weight are S and P in y = D (x - x_e)
        (lag_terminal.py); None without it (D = I)."""
        if self.lag is None:
            return None
        return terminal_map(self.lag.inertia, eta_d)

    def invariance_lmi_max_eig(self) -> float:
        """Largest eigenvalue of A_K^T S + S A_K: <= 0 makes (30) invariant (docs/method.md §6
        item 6)."""
        return float(np.max(np.linalg.eigvalsh(self.A_K.T @ self.S + self.S @ self.A_K)))


def constant_C(inertia, angle_max) -> np.ndarray:
    """C of (18)."""
    jx, jy, jz = inertia
    return np.array([jx * math.sqrt(1 + math.sin(angle_max) ** 2), jy, jz])


def constant_M(inertia, angle_max) -> np.ndarray:
    """M of (19), with its factor 1/2 (docs/method.md §6 item 1: Table 1 prints 2 M)."""
    jx, jy, jz = inertia
    root = math.sqrt(1 + math.sin(angle_max) ** 2)
    return 0.5 * np.array([
        jx + 2 * abs(jz - jy),
        2 * jy + 2 * root * abs(jz - jx),
        2 * jz + 2 * root * abs(jx - jy),
    ])


def largest_eps(C, M, torque_max) -> float:
    """eps_max of (20): the smallest positive root of M_i e^2 + C_i e = u_max,i
    (docs/method.md §6 item 2)."""
    C, M, u = (np.asarray(a, dtype=float) for a in (C, M, torque_max))
    roots = (-C + np.sqrt(C * C + 4 * M * u)) / (2 * M)
    return float(np.min(roots))


def gain_matrix(K_angle, K_rate) -> np.ndarray:
    """K of (29): mu = K (x - x_e)."""
    return np.hstack([np.diag(K_angle), np.diag(K_rate)])


def closed_loop_matrix(K) -> np.ndarray:
    """A_K = [0 I; K]: the CTC loop is a double integrator per axis driven by mu = K e."""
    return np.vstack([np.hstack([np.zeros((3, 3)), np.eye(3)]), K])


def sampled_closed_loop_matrix(K, delta) -> np.ndarray:
    """A_d = Phi + Gamma K: the double integrator with mu held for one sample."""
    Phi = np.block([[np.eye(3), delta * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
    Gamma = np.vstack([0.5 * delta**2 * np.eye(3), delta * np.eye(3)])
    return Phi + Gamma @ K


def control_torque_max(config: Config) -> np.ndarray:
    """The torque left for control: torque_max, less the disturbance bound with the table."""
    torque_max = np.asarray(config.constraints.torque_max, dtype=float)
    if config.disturbance is None:
        return torque_max
    return torque_max - np.asarray(config.disturbance.torque_max, dtype=float)


def design(config: Config) -> Design:
    """Run Procedure 1 for a configuration, and design the disturbance estimator if it has
    a [disturbance] table."""
    inertia = config.vehicle.inertia
    cons = config.constraints
    ctl = config.controller
    phi_max = cons.angle_max

    C = constant_C(inertia, phi_max)
    M = constant_M(inertia, phi_max)
    u_control = control_torque_max(config)
    eps_max = largest_eps(C, M, u_control)
    L = float(np.sum((C + M * eps_max) ** 2))
    K = gain_matrix(ctl.K_angle, ctl.K_rate)
    A_K = closed_loop_matrix(K)
    S = np.eye(6) + K.T @ K
    Q = np.diag(ctl.Q)
    R = np.diag(ctl.R)
    R_star = max(ctl.R) * L * S  # (38), with equality (R is diagonal)
    # (37): A_K^T P + P A_K + Q + R* = 0, axis by axis (the same bits on every CPU).
    P_cont = axis_lyapunov(A_K, Q + R_star, axes=3, discrete=False)
    A_d = sampled_closed_loop_matrix(K, ctl.sample_time)
    stage = (1 + DISCRETE_STAGE_INFLATION) * ctl.sample_time * (Q + R_star)
    P_disc = axis_lyapunov(A_d, stage, axes=3, discrete=True)
    rate_bound = cons.rate_max / math.sqrt(1 + math.sin(phi_max) ** 2)
    d = Design(C=C, M=M, eps_max=eps_max, L=L, K=K, A_K=A_K, S=S, Q=Q, R=R, R_star=R_star,
               P_continuous=P_cont, P_discrete=P_disc, terminal_weight=ctl.terminal_weight,
               terminal_weight_scale=ctl.terminal_weight_scale,
               eps_rate_bound=rate_bound, angle_max=phi_max, sample_time=ctl.sample_time,
               control_torque_max=u_control)
    if config.actuator is not None:
        lag = lag_terminal(config, K, Q, R, u_control)
        d = replace(d, A_K=lag.A_c, S=lag.S, Q=lag.Q, R_star=lag.R_star,
                    P_continuous=lag.P_continuous, P_discrete=lag.P_discrete,
                    eps_max=lag.eps_torque, lag=lag)
    return d
