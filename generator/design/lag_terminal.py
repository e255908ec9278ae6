"""Terminal ingredients with the actuator lag in the state (an [actuator] table): the terminal
law, the terminal set's shape S, its radius and the terminal weight P for x = [eta, eta_dot,
tau] (docs/method.md §12.2).

The terminal law is the CTC law extended through the lag by backstepping
(model.lag_terminal_law): u = tau_c + T tau_c_dot, with tau_c the CTC torque (7)-(8). Per axis,
on the linearization at the level set point, with zeta = tau / J - mu the acceleration's error
(mu = K_angle e + K_rate e_dot), the closed loop is
    e_dot = A_K e + [0; 1] zeta,   zeta_dot = -zeta / T,
the paper's CTC loop driven by an error that decays at the motor's own rate.

Away from the level set point the plant's own linearization is d eta_ddot = (J W(eta_d))^-1
d tau: the same loop holds in the coordinates y = D(eta_d) (x - x_e), D = blkdiag(I, J
W(eta_d)^-1 J^-1) (D = I at the level set point). So the terminal set and weight are those of
the level set point in y: X_f(eta_d) = {y' S y <= eps^2}, V = y' P y (Design.terminal_map). Without
D the decrease fails at set points of half a degree (a margin of -0.03 at 0.5 deg, -0.65 at
5 deg, paper.toml): the torque the CTC law needs there is J W(eta_d) mu, not J mu.

The set: in (e, zeta), S_xi = blkdiag(S_e, s) per axis with S_e = I + K'K the paper's (30) and
s = max(1, c T), c = (S_e b)' (-(A_K' S_e + S_e A_K))^-1 (S_e b), b = [0; 1]: twice the s at
which the Schur complement of A_xi' S_xi + S_xi A_xi vanishes, so that the ellipsoid is
invariant under the linearized loop with margin. In x it is S = Tm' S_xi Tm, Tm the linear map
(e, tau) -> (e, zeta). S_xi's (e, e) block of the inverse is S_e^-1 <= I, so the angle and rate
extents are at most eps, exactly as for (30): the angle and rate terms of (33) hold unchanged.
The radius: the torque term eps_max of (20) is replaced by the largest eps at which the
linearized law's command and the applied torque tau use at most LAG_TORQUE_SHARE of the box on
the ellipsoid (the rest covers the nonlinear terms, which only the sampled certificate C2
checks).

The weight: P_continuous solves A_c' P + P A_c + (1 + LAG_COST_INFLATION) (Q + R*) = 0, and
P_discrete A_d' P A_d - P + (1 + LAG_COST_INFLATION) delta (Q + R*) = 0, with A_c and A_d the
continuous and sampled closed loops of the prediction model linearized at the level set point
(the model's RK4 step with the exact lag, linear there: _axis_loop), Q = blkdiag(Q, 0) and
R* = K_u' R K_u, K_u the law's gain there.
Both are axis by axis (lyapunov.axis_lyapunov: the same bits on every CPU). What is proven
holds on the linearization; the nonlinear model (W(eta) != I, the gyroscopic terms) is covered
by the sampled certificates only (certificates.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.lyapunov import axis_lyapunov

# The share of the torque box the linearized terminal law and the applied torque may use on
# the terminal set; the nonlinear terms use the rest (certificate C2_sampled).
LAG_TORQUE_SHARE = 0.8
# The stage weight's inflation in both Lyapunov equations: the margin for the nonlinear terms
# and the held sample that the linearization leaves out (certificates C4_sampled and
# sampled_decrease check it).
LAG_COST_INFLATION = 0.1
# The weight of zeta (in units of the smallest angle weight of Q per (rad/s^2)^2) added to
# both Lyapunov equations' stage weight: the decrease's margin in the torque's direction.
LAG_ERROR_WEIGHT = 1.0
AXES = 3
# The set points (phi_d, theta_d) on which the torque term of the radius is evaluated: a
# TORQUE_GRID x TORQUE_GRID grid over the angle box (C2_sampled checks between them).
TORQUE_GRID = 9


def torque_map_inverse(inertia, phi: float, theta: float) -> np.ndarray:
    """J W(eta_d) J^-1: the applied torque tau = this times the hover-frame torque of y."""
    s, c = np.sin, np.cos
    W = np.array([[1.0, 0.0, -s(theta)],
                  [0.0, c(phi), s(phi) * c(theta)],
                  [0.0, -s(phi), c(phi) * c(theta)]])
    J = np.asarray(inertia, dtype=float)
    return (J[:, None] * W) / J[None, :]


def terminal_map(inertia, eta_d) -> np.ndarray:
    """D(eta_d) = blkdiag(I, J W(eta_d)^-1 J^-1) (9 x 9): y = D (x - x_e)."""
    D = np.eye(3 * AXES)
    D[2 * AXES:, 2 * AXES:] = np.linalg.inv(torque_map_inverse(inertia, float(eta_d[0]),
                                                               float(eta_d[1])))
    return D


def invariant_error_shape(A_e: np.ndarray, k: np.ndarray) -> np.ndarray:
    """The (e, e_dot) block of the terminal set's shape for one axis: the paper's (30), I +
    k'k, when A_e' S + S A_e is negative definite for it (well damped, slow gains: -2/-2);
    otherwise I + k'k + beta X, X the solution of A_e' X + X A_e = -I and beta twice the
    largest eigenvalue of A_e'(I + k'k) + (I + k'k)A_e, so that the shape's derivative is
    at most -lambda I. Fast gains (a law as fast as the motors allow) fail (30)'s LMI: the
    k'k term's derivative grows as |k|^3 against the |k|^2 of the decay. The added term keeps
    S_e >= I (the angle and rate extents of (33) hold) and makes the set invariant."""
    S0 = np.eye(2) + np.outer(k, k)
    (a, b), (_, c) = (A_e.T @ S0 + S0 @ A_e).tolist()
    largest = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)  # closed form: the same bits anywhere
    if largest < 0:
        return S0
    X = axis_lyapunov(A_e, np.eye(2), axes=1, discrete=False)
    return S0 + 2.0 * largest * X


def _torque_radius(S, K_u, inertia, torque_max, phi, theta) -> float:
    """The largest eps at which the linearized command and the applied torque use at most
    LAG_TORQUE_SHARE of the box on X_f of the set point (phi, theta): both are N K y with N
    = J W J^-1, y' S y <= eps^2."""
    N = torque_map_inverse(inertia, phi, theta)
    S_inv = np.linalg.inv(S)
    selector = np.zeros((AXES, 3 * AXES))
    selector[:, 2 * AXES:] = np.eye(AXES)
    extents = [np.sqrt(np.einsum("ij,jk,ik->i", N @ M, S_inv, N @ M)) for M in (K_u, selector)]
    return float(np.min(LAG_TORQUE_SHARE * torque_max / np.maximum(*extents)))


@dataclass(frozen=True)
class LagTerminal:
    """The lag's terminal ingredients (9 x 9 matrices in x - x_e)."""

    time_constant: np.ndarray  # (3,) s
    inertia: np.ndarray  # (3,) the diagonal of J (of terminal_map)
    A_c: np.ndarray  # the continuous closed loop, linearized at the level set point
    A_d: np.ndarray  # the sampled closed loop (RK4 with the exact lag, u held), linearized
    K_u: np.ndarray  # (3, 9) the terminal law's gain there
    S: np.ndarray
    Q: np.ndarray
    R_star: np.ndarray
    P_continuous: np.ndarray
    P_discrete: np.ndarray
    eps_torque: float  # the torque term of the radius (replaces (20))
    S_xi: np.ndarray  # the set in the coordinates (e, zeta), 9 x 9
    coordinates: np.ndarray  # Tm: (e, zeta) = Tm (x - x_e)


def _axis_pattern(matrix: np.ndarray) -> np.ndarray:
    """The matrix with the entries that couple two axes set to zero. At the level set point
    they are exact zeros of the derivatives (W = I, the gyroscopic terms quadratic); this
    only removes signed zeros' doubt for axis_lyapunov."""
    n = matrix.shape[0]
    axis = np.arange(n) % AXES
    return np.where(axis[:, None] == axis[None, :], matrix, 0.0)


def _axis_loop(J: float, ka: float, kr: float, T: float, delta: float):
    """One axis of the closed loop linearized at the level set point, state (angle error,
    rate error, tau): the law's gain k_u (u = k_u x: tau_c = J (ka p + kr v) and T tau_c_dot
    = T J (ka v + kr tau / J)), the continuous A (p' = v, v' = tau / J, tau' = (u - tau) / T)
    and the sampled A_d: the prediction model's RK4 step with the lag's exact tau(s) (model.py),
    which is linear here, applied to the basis vectors (so it is the model's Jacobian)."""
    k_u = np.array([J * ka, J * (kr + T * ka), T * kr])
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / J], [0.0, 0.0, -1.0 / T]])
    A[2] += k_u / T
    columns = []
    for x in np.eye(3):
        p, v, t = x
        u = float(k_u @ x)

        def tau(s):
            return u + (t - u) * np.exp(-s / T)
        t0, tm, te = tau(0.0), tau(0.5 * delta), tau(delta)
        k1v, k2v, k3v = t0 / J, tm / J, tm / J
        k1p, k2p, k3p, k4p = v, v + 0.5 * delta * k1v, v + 0.5 * delta * k2v, v + delta * k3v
        columns.append([p + delta / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p),
                        v + delta / 6.0 * (t0 + 4 * tm + te) / J, te])
    return k_u, A, np.array(columns).T


def lag_terminal(config: Config, K: np.ndarray, Q6: np.ndarray, R: np.ndarray,
                 torque_max: np.ndarray) -> LagTerminal:
    n = 3 * AXES
    delta = config.controller.sample_time
    A_c, A_d, K_u = np.zeros((n, n)), np.zeros((n, n)), np.zeros((AXES, n))
    T = np.asarray(config.actuator.time_constant, dtype=float)
    inertia = np.asarray(config.vehicle.inertia, dtype=float)
    S_xi = np.zeros((n, n))
    Tm = np.zeros((n, n))
    for i in range(AXES):
        ka, kr = K[i, i], K[i, AXES + i]
        index = [i, AXES + i, 2 * AXES + i]
        k_u, A, A_sampled = _axis_loop(float(inertia[i]), ka, kr, float(T[i]), delta)
        A_c[np.ix_(index, index)], A_d[np.ix_(index, index)] = A, A_sampled
        K_u[i, index] = k_u
        A_e = np.array([[0.0, 1.0], [ka, kr]])
        S_e = invariant_error_shape(A_e, np.array([ka, kr]))
        M_e = A_e.T @ S_e + S_e @ A_e
        Sb = S_e @ np.array([0.0, 1.0])
        c = float(Sb @ np.linalg.solve(-M_e, Sb))
        S_xi[np.ix_(index, index)] = np.block([[S_e, np.zeros((2, 1))],
                                               [np.zeros((1, 2)), c * T[i]]])
        Tm[i, i] = Tm[AXES + i, AXES + i] = 1.0
        Tm[2 * AXES + i, [i, AXES + i, 2 * AXES + i]] = [-ka, -kr, 1.0 / inertia[i]]
    S = Tm.T @ S_xi @ Tm
    S = 0.5 * (S + S.T)

    Q = np.zeros((n, n))
    Q[:6, :6] = Q6
    R_star = K_u.T @ R @ K_u
    # The margin in the torque's direction: the stage cost weighs zeta not at all (it is a
    # function of the applied torque, which l does not see), so the inflation alone leaves
    # the decrease there to the exact cancellation of the linearization.
    zeta = Tm[2 * AXES:]
    weight = ((1.0 + LAG_COST_INFLATION) * (Q + R_star)
              + LAG_ERROR_WEIGHT * float(np.min(np.diag(Q6))) * zeta.T @ zeta)
    P_cont = axis_lyapunov(A_c, weight, axes=AXES, discrete=False)
    P_disc = axis_lyapunov(A_d, config.controller.sample_time * weight, axes=AXES,
                           discrete=True)

    eps_torque = min(_torque_radius(S, K_u, inertia, torque_max, phi, theta)
                     for phi in np.linspace(-config.constraints.angle_max,
                                            config.constraints.angle_max, TORQUE_GRID)
                     for theta in np.linspace(-config.constraints.angle_max,
                                              config.constraints.angle_max, TORQUE_GRID))
    return LagTerminal(T, inertia, A_c, A_d, K_u, S, Q, R_star, P_cont, P_disc, eps_torque,
                       S_xi, Tm)
