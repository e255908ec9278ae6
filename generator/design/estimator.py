"""Estimator of the disturbance torque d of the [disturbance] table: its gain and its certificate.

Disturbance model (offset-free MPC): J W eta_ddot + J W_dot eta_dot + omega x (J omega) = u + d,
d constant (d+ = d). d enters like the torque, so the RK4 model of model.py predicts with u + d.

The estimator is a disturbance observer on the one-sample prediction error of the rates. At
sample k, with the measured x_k and x_{k-1}, the torque u_{k-1} that acted over the last sample
and the previous estimate d_hat_{k-1}:

    x_pred = RK4(x_{k-1}, u_{k-1} + d_hat_{k-1})
    d_hat_k = clamp(d_hat_{k-1} + K_o (eta_dot_k - eta_dot_pred), -d_max, d_max)

eta_dot = x[3:6]. All six states are measured, so the state needs no estimate; d does.

Error dynamics, e = d - d_hat. The rate prediction error is G_bar e_{k-1}, where G_bar is the
mean of G(x, v) = d RK4(x, v)[3:6] / dv over v between u + d_hat and u + d (mean-value
theorem), so e_k = (I - K_o G_bar) e_{k-1} before the clamp. On the linearization of the
augmented model z = (x, d), z+ = [[A, B], [0, I]] z, y = x, this is the filtered observer
with gain M_o = [I; K_o Pi] (Pi takes the rates): its error matrix
A_aug (I - M_o C) = [B; I] [-K_o Pi, I] has rank 3 and the same non-zero eigenvalues as
I - K_o Pi B = I - K_o G. Hence:

- gain: K_o = (1 - p) G_0^-1 with G_0 = G at the level hover (x = 0, net torque 0) and
  p = exp(-bandwidth delta): at the hover the error decays as exp(-bandwidth t) on each axis;
- certificate of the linearization: the spectral radius of I - K_o G(x, v) is < 1 at every
  point of a grid of the envelope (the set points with x = x_e, v = 0 among them);
- contraction certificate, for the nonlinear error and the clamp: ||I - K_o G(x, v)||_2 < 1 on
  the grid. I - K_o G_bar is an average of such matrices, so the same bound holds for it, and
  the clamp (a projection onto a box that contains d) cannot increase ||e||_2: then
  ||e_k||_2 <= c ||e_{k-1}||_2 along any trajectory in the envelope.

The envelope: |phi|, |theta| <= angle_max; body rates |omega_i| <= rate_max on all three axes
(the OCP leaves the yaw rate free: the grid assumes the roll and pitch bound for it too); net
torque |v_i| <= torque_max_i + d_max_i (applied torque plus d or d_hat). psi does not enter G:
W (3) and hence (9) depend on phi, theta, eta_dot and v only, so the grid holds psi = 0.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Callable

import casadi as ca
import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import Design

# Grid of the envelope, points per coordinate: odd, so that 0 and both ends are on it.
ANGLE_POINTS = 7  # phi, theta
RATE_POINTS = 5  # omega_x, omega_y, omega_z
TORQUE_POINTS = 3  # net torque per axis


@dataclass(frozen=True)
class EnvelopePoint:
    """Where a worst case of the certificate is: the state and the net torque u + d."""

    x: np.ndarray  # 6
    net_torque: np.ndarray  # 3, N m


@dataclass(frozen=True)
class Worst:
    """The largest value of a figure over the grid, and where it is."""

    value: float
    at: EnvelopePoint


@dataclass(frozen=True)
class DisturbanceEstimator:
    """The observer's numbers and its certificate: everything the python-rti controller and
    the generated C need to run exactly this estimator."""

    bound: np.ndarray  # d_max (3), N m: the clamp of d_hat
    bandwidth: float  # rad/s
    pole: float  # p = exp(-bandwidth delta), the error eigenvalue at the level hover
    gain: np.ndarray  # K_o, 3x3, N m per rad/s of rate prediction error
    set_point_spectral_radius: Worst  # at the equilibria x = [eta_d, 0], v = 0
    spectral_radius: Worst  # over the envelope (the set points included)
    contraction: Worst  # largest ||I - K_o G||_2 over the envelope
    grid_points: int


def rate_input_jacobian(model) -> ca.Function:
    """G(x, v) = d RK4(x, v)[3:6] / dv: how a torque held for one sample moves the rates.

    With the lag ([actuator] table) d acts on the body directly, so it shifts both the
    state's net torque tau and the command: G(x, v) = d RK4([x, v + d], v + d)[3:6] / dd at
    d = 0, with the applied torque at the command (tau = v, its steady state: the grid's
    points are those of the hover and of held torques)."""
    x = ca.SX.sym("x", 6)
    v = ca.SX.sym("v", 3)
    if model.nx != 6:
        d = ca.SX.sym("d", 3)
        shifted = model.rk4(ca.vertcat(x, v + d), v + d)[3:6]
        G = ca.substitute(ca.jacobian(shifted, d), d, ca.DM.zeros(3))
        return ca.Function("rate_input_jacobian", [x, v], [G], ["x", "v"], ["G"])
    return ca.Function("rate_input_jacobian", [x, v], [ca.jacobian(model.rk4(x, v)[3:], v)],
                       ["x", "v"], ["G"])


def envelope_grid(model, config: Config) -> tuple[np.ndarray, np.ndarray]:
    """The grid of the envelope: n x 6 states (psi = 0) and n x 3 net torques."""
    cons = config.constraints
    a, r = cons.angle_max, cons.rate_max
    v_max = np.asarray(cons.torque_max) + np.asarray(config.disturbance.torque_max)
    angles = np.linspace(-a, a, ANGLE_POINTS)
    rates = np.linspace(-r, r, RATE_POINTS)
    levels = np.linspace(-1.0, 1.0, TORQUE_POINTS)
    eta = np.array([(phi, theta, 0.0) for phi, theta in itertools.product(angles, angles)])
    omega = np.array(list(itertools.product(rates, repeat=3)))
    torques = np.array(list(itertools.product(levels, repeat=3))) * v_max
    # Every (attitude, body rates) pair, eta_dot = W^-1(eta) omega, then every torque.
    eta_pairs = np.repeat(eta, len(omega), axis=0)
    omega_pairs = np.tile(omega, (len(eta), 1))
    eta_dot = np.array(model.eta_dot_from_rates.map(len(eta_pairs))(eta_pairs.T,
                                                                     omega_pairs.T)).T
    states = np.hstack([eta_pairs, eta_dot])
    x = np.repeat(states, len(torques), axis=0)
    v = np.tile(torques, (len(states), 1))
    return x, v


def error_matrices(G_function: ca.Function, gain: np.ndarray, x: np.ndarray,
                   v: np.ndarray) -> np.ndarray:
    """I - K_o G(x_j, v_j) for each row j: n x 3 x 3."""
    n = len(x)
    G = np.array(G_function.map(n)(x.T, v.T)).reshape(3, n, 3).transpose(1, 0, 2)
    return np.eye(3) - np.einsum("ij,njk->nik", gain, G)


def _worst(values: np.ndarray, x: np.ndarray, v: np.ndarray) -> Worst:
    j = int(np.argmax(values))
    return Worst(float(values[j]), EnvelopePoint(x[j].copy(), v[j].copy()))


def _spectral_radii(matrices: np.ndarray) -> np.ndarray:
    return np.max(np.abs(np.linalg.eigvals(matrices)), axis=1)


def design_estimator(config: Config, design: Design, model) -> DisturbanceEstimator:
    """The observer gain for config.disturbance and its certificate on the envelope; model:
    the design's prediction model (problem/model.py build_model)."""
    G_function = rate_input_jacobian(model)
    bandwidth = config.disturbance.estimator_bandwidth
    pole = math.exp(-bandwidth * config.controller.sample_time)
    G_0 = np.array(G_function(np.zeros(6), np.zeros(3)))
    gain = (1.0 - pole) * np.linalg.inv(G_0)

    x, v = envelope_grid(model, config)
    matrices = error_matrices(G_function, gain, x, v)
    at_set_point = np.all(x[:, 3:] == 0.0, axis=1) & np.all(v == 0.0, axis=1)
    radii = _spectral_radii(matrices)
    return DisturbanceEstimator(
        bound=np.array(config.disturbance.torque_max, dtype=float),
        bandwidth=bandwidth,
        pole=pole,
        gain=gain,
        set_point_spectral_radius=_worst(radii[at_set_point], x[at_set_point],
                                         v[at_set_point]),
        spectral_radius=_worst(radii, x, v),
        contraction=_worst(np.linalg.norm(matrices, 2, axis=(1, 2)), x, v),
        grid_points=len(x),
    )


def with_estimator(config: Config, design: Design,
                   build_model: Callable[[Config, Design], object]) -> Design:
    """design with its observer: with a [disturbance] table and Design.estimator not yet set
    (procedure.design leaves it None), the one designed here on the model build_model makes
    (problem/model.py build_model: design/ comes before problem/); otherwise design
    unchanged, and no model is built."""
    if config.disturbance is None or design.estimator is not None:
        return design
    return replace(design, estimator=design_estimator(config, design,
                                                      build_model(config, design)))
