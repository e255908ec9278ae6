"""The simulated vehicle: the rigid body (1)-(2) with the body rates omega as its state.

This is the "true" plant of the closed-loop simulations. It is written independently of the
controllers' eta_dot-form model (model.py, (6)/(9)): its state is [eta, omega], it integrates
eta_dot = W^-1(eta) omega (1) and Euler's equations J omega_dot = -omega x (J omega) + u (2),
and it writes W^-1 of (3) itself, so that a mistake in one formulation cannot hide in both.

The torque is held over each sample (zero-order hold); PlantOptions.disturbance, a constant
body torque that no controller knows, is added to it. Integration: fixed-step RK4 with
`substeps` steps per sample. With the torque held, the right-hand side is smooth over a
sample, and the default 10 substeps (1 ms at delta = 10 ms) keep the error far below anything
the controllers can see: against a DOP853 reference at rtol 1e-13 it is below 1e-10 rad or
rad/s per sample within the paper's limits (5 deg, 2 rad/s, any admissible torque), and below
1e-9 at 40 deg and 6 rad/s (tests/unit/test_plant.py checks both and the fourth order). RK4 in
plain floats costs about 0.1 ms per sample, so a 1500-step run takes a fraction of a second
of plant time; solve_ivp at that tolerance would take seconds.

Actuator lag (PlantOptions.actuator_lag = tau > 0, not modelled by the controllers): the
torque acting on the body, u_a, follows the commanded one through a first-order lag
tau du_a/dt = u_c - u_a. With u_c held over the sample, the lag has the exact solution
u_a(s) = u_c + (u_a(0) - u_c) exp(-s / tau) at time s into the sample; the RK4 stages evaluate
(2) with this u_a(s) at their own times, so the lag itself carries no discretization error and
the rigid body keeps RK4's fourth order (tests/unit/test_plant.py checks a lagged step against
the closed-form response). The exponential enters omega through the stages as Simpson's rule,
with a relative error of about (h / tau)^4 / 2880 per substep h: 2e-9 at tau = 20 ms, 6e-7 at
5 ms, 4e-4 at 1 ms with the default h = 1 ms; for tau below h the error stays below the torque
step held for h / 6 (raise `substeps` for such lags). u_a is part of the plant's state and
starts at zero; tau = 0 is no lag, u_a = u_c.

What the controller receives (docs/method.md §6 item 11) is
x = [eta_meas, W^-1(eta_meas) omega_meas]: the angles and the gyro rates, each with optional
Gaussian noise, converted to Euler-angle rates.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from attitude_nmpc.config import Config


class PlantError(RuntimeError):
    """The simulated vehicle left the domain where (1)-(3) are defined (|theta| = 90 deg)."""


@dataclass(frozen=True)
class PlantOptions:
    """How the simulated vehicle differs from the controller's model, and how it is measured."""

    inertia_mismatch: tuple[float, float, float] = (1.0, 1.0, 1.0)  # true J_i = factor_i J_i
    gyro_noise: float = 0.0  # standard deviation of each measured body rate, rad/s
    angle_noise: float = 0.0  # standard deviation of each measured Euler angle, rad
    input_delay: bool = False  # apply the torque computed one sample earlier (zero at first)
    disturbance: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N m, constant, added to the torque
    actuator_lag: float = 0.0  # s, time constant of the first-order actuator lag (0: none)
    seed: int = 0  # seed of the numpy Generator that draws the measurement noise
    substeps: int = 10  # RK4 steps per sample

    def __post_init__(self):
        factors = tuple(float(f) for f in self.inertia_mismatch)
        if len(factors) != 3 or not all(math.isfinite(f) and f > 0 for f in factors):
            raise ValueError(f"inertia_mismatch must be 3 finite factors > 0, got "
                             f"{self.inertia_mismatch!r}")
        object.__setattr__(self, "inertia_mismatch", factors)
        disturbance = tuple(float(d) for d in self.disturbance)
        if len(disturbance) != 3 or not all(math.isfinite(d) for d in disturbance):
            raise ValueError(f"disturbance must be 3 finite torques (N m), got "
                             f"{self.disturbance!r}")
        object.__setattr__(self, "disturbance", disturbance)
        for name in ("gyro_noise", "angle_noise"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite standard deviation >= 0, got {value!r}")
        if not (math.isfinite(self.actuator_lag) and self.actuator_lag >= 0):
            raise ValueError(f"actuator_lag must be a finite time constant >= 0 (s), got "
                             f"{self.actuator_lag!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {self.substeps!r}")

    def as_dict(self) -> dict:
        return asdict(self)


def euler_rates(phi: float, theta: float, omega) -> tuple[float, float, float]:
    """eta_dot = W^-1(eta) omega, (1) with W^-1 of (3); yaw does not enter W."""
    wx, wy, wz = omega
    s_phi, c_phi = math.sin(phi), math.cos(phi)
    c_theta, t_theta = math.cos(theta), math.tan(theta)
    return (wx + s_phi * t_theta * wy + c_phi * t_theta * wz,
            c_phi * wy - s_phi * wz,
            (s_phi * wy + c_phi * wz) / c_theta)


def rigid_body_derivative(state: np.ndarray, u, inertia) -> np.ndarray:
    """d/dt [eta, omega] of (1)-(2) for a diagonal J = diag(inertia)."""
    phi, theta, _, wx, wy, wz = state.tolist()
    jx, jy, jz = inertia
    ux, uy, uz = u
    eta_dot = euler_rates(phi, theta, (wx, wy, wz))
    # (2) per axis: -(omega x J omega)_x = (J_y - J_z) omega_y omega_z, and cyclically.
    return np.array([*eta_dot,
                     ((jy - jz) * wy * wz + ux) / jx,
                     ((jz - jx) * wz * wx + uy) / jy,
                     ((jx - jy) * wx * wy + uz) / jz])


def integrate_sample(state: np.ndarray, u, inertia, duration: float, substeps: int,
                     u_start=None, lag: float = 0.0) -> np.ndarray:
    """[eta, omega] after `duration` seconds: `substeps` RK4 steps. The torque is u held, or
    with lag > 0 the first-order lag's exact response u + (u_start - u) exp(-s / lag) to u
    held, from u_start at s = 0."""
    h = duration / substeps
    s = np.asarray(state, dtype=float)
    u = np.array(u, dtype=float)
    if lag > 0:
        gap = np.asarray(u_start, dtype=float) - u

        def torque(t):
            return tuple((u + gap * math.exp(-t / lag)).tolist())
    else:
        held = tuple(u.tolist())

        def torque(t):
            return held
    for i in range(substeps):
        t = i * h
        mid = torque(t + 0.5 * h)
        k1 = rigid_body_derivative(s, torque(t), inertia)
        k2 = rigid_body_derivative(s + 0.5 * h * k1, mid, inertia)
        k3 = rigid_body_derivative(s + 0.5 * h * k2, mid, inertia)
        k4 = rigid_body_derivative(s + h * k3, torque(t + h), inertia)
        s = s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return s


class Plant:
    """One simulated vehicle. State [phi, theta, psi, omega_x, omega_y, omega_z] (rad, rad/s)."""

    def __init__(self, config: Config, options: PlantOptions = PlantOptions()):
        self.options = options
        self.sample_time = config.controller.sample_time
        self.inertia = tuple(j * f for j, f in zip(config.vehicle.inertia,
                                                   options.inertia_mismatch))
        self.reset()

    def reset(self, state=None) -> None:
        """Start again at `state` ([eta, omega], default at rest level) with a fresh noise seed."""
        self.state = np.zeros(6) if state is None else np.array(state, dtype=float)
        if self.state.shape != (6,):
            raise ValueError(f"plant state must have 6 entries, got shape {self.state.shape}")
        self.steps = 0  # samples advanced since reset; the time is steps * sample_time
        self._pending_torque = np.zeros(3)  # what the one-sample input delay applies next
        self.actuator_torque = np.zeros(3)  # u_a, the lagged torque of the actuators (N m)
        self._rng = np.random.default_rng(self.options.seed)

    @property
    def eta(self) -> np.ndarray:
        return self.state[:3].copy()

    @property
    def omega(self) -> np.ndarray:
        return self.state[3:].copy()

    def eta_dot(self) -> np.ndarray:
        """True Euler-angle rates W^-1(eta) omega."""
        return np.array(euler_rates(self.state[0], self.state[1], self.state[3:]))

    def measure(self) -> np.ndarray:
        """The controller's input x = [eta_meas, W^-1(eta_meas) omega_meas] (docs/method.md
        §6 item 11).

        Six standard normals are drawn at every call, whatever the noise levels, so that the
        gyro noise sequence of a seed does not depend on the angle noise level and back.
        """
        draw = self._rng.standard_normal(6)
        eta_meas = self.state[:3] + self.options.angle_noise * draw[:3]
        omega_meas = self.state[3:] + self.options.gyro_noise * draw[3:]
        return np.array([*eta_meas, *euler_rates(eta_meas[0], eta_meas[1], omega_meas)])

    def advance(self, u_command) -> np.ndarray:
        """Hold a torque for one sample and integrate. Returns the torque actually applied:
        u_command, or with input_delay the command of the previous call (zero at first).
        With actuator_lag, that torque is the lag's input: the torque acting on the body
        moves from self.actuator_torque towards it (a convex combination of the two, so
        within the torque bounds whenever the applied torques are)."""
        u_command = np.array(u_command, dtype=float)
        if u_command.shape != (3,) or not np.all(np.isfinite(u_command)):
            raise ValueError(f"torque must be 3 finite numbers, got {u_command!r}")
        if self.options.input_delay:
            applied, self._pending_torque = self._pending_torque, u_command
        else:
            applied = u_command
        d = np.array(self.options.disturbance)
        lag = self.options.actuator_lag
        new_state = integrate_sample(self.state, applied + d, self.inertia, self.sample_time,
                                     self.options.substeps, self.actuator_torque + d, lag)
        self.steps += 1
        if not np.all(np.isfinite(new_state)) or abs(new_state[1]) >= 0.5 * math.pi:
            raise PlantError(f"at t = {self.steps * self.sample_time:.6g} s the vehicle reached "
                             f"theta = {math.degrees(new_state[1]):.6g} deg: the Euler angles "
                             "(3) are singular at |theta| = 90 deg")
        self.state = new_state
        self.actuator_torque = (applied + (self.actuator_torque - applied)
                                * math.exp(-self.sample_time / lag) if lag > 0 else applied)
        return applied.copy()
