"""The fallback law of rung 3 (docs/method.md §9.1): a computed-torque law that keeps the angle
and rate limits, python-rti's copy of c_runtime/rti/fallback_law.c (operation for operation).

Per axis it chooses the Euler rate w of the next sample (the angular acceleration
mu = (w - v) / delta held over the sample) and imposes it by the CTC inversion (6),
u = J W(eta) mu + b(eta, eta_dot) (- d_hat). w is the CTC law's own (8), clipped:
- roll and pitch: into the rates for which the next sample is viable with the braking
  acceleration a (next angle within the limit, and its stopping point
  p + w |w| / (2 a) too), with the emergency braking where a does not suffice (outside the
  viable set), then into the body-rate limit through W at the predicted angles;
- yaw: into +-yaw_rate_max, which bounds its coupling into omega_x, omega_y;
- every axis: into v +- a delta (|mu| <= a, within the torque).
Where not all can be met, the priorities are: the torque, then the rate, then the angle.
With an [actuator] table the torque acts through the motors' lag: the law's torque is then
the mean applied torque it wants over the coming sample, and the command is the one that
gives that mean from the applied torque's estimate (lag_command; docs/method.md §12.6).
The limits are the configuration's tightened by MARGIN (what the sampled nonlinear model
adds to the exact double integrator). The numbers: FallbackLaw (the generator writes them
into <name>_internal.h and <name>_data.c).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import Design
from attitude_nmpc.reference.prediction_model import PredictionModel

BRAKING_SHARE = 0.4  # a_i = BRAKING_SHARE u_max_i / J_i: the rest covers b and the coupling
EMERGENCY_SHARE = 0.9  # outside the viable set: braking up to this share of u_max_i / J_i
YAW_COUPLING_SHARE = 0.25  # |sin(angle_max) yaw_rate_max| = this share of the rate limit
MARGIN = 0.02  # the limits the law keeps: (1 - MARGIN) angle_max, (1 - MARGIN) rate_max
VIABILITY_FACTOR = 1.5  # angle_max >= 1.5 a delta^2 (docs/method.md §9.1)


@dataclass(frozen=True)
class FallbackLaw:
    """The law's numbers, from the configuration and the design's K."""

    acceleration: tuple[float, float, float]  # a_i, rad/s^2: |mu_i| <= a_i
    emergency: tuple[float, float]  # rad/s^2, roll and pitch braking outside the viable set
    angle_max: float  # rad, the tightened angle limit
    rate_max: float  # rad/s, the tightened body-rate limit
    yaw_rate_max: float  # rad/s, |psi_dot| kept below this
    K: np.ndarray  # (3, 6), the CTC gains of (29)
    inertia: np.ndarray  # (3,), the diagonal of J
    u_max: np.ndarray  # (3,)
    delta: float  # s
    # with an [actuator] table: c_i = (T_i / delta) (1 - exp(-delta / T_i)), the share of the
    # applied torque at the start of a sample in its mean over the sample (None: no lag)
    lag_mean_share: tuple[float, float, float] | None = None

    @classmethod
    def from_design(cls, config: Config, design: Design) -> "FallbackLaw":
        delta = config.controller.sample_time
        angle_max = (1.0 - MARGIN) * config.constraints.angle_max
        rate_max = (1.0 - MARGIN) * config.constraints.rate_max
        authority = [BRAKING_SHARE * u / j for u, j in
                     zip(config.constraints.torque_max, config.vehicle.inertia)]
        # The conditions of the viability argument: a braking sample does not overshoot the
        # rate box, and the angle range holds a sample's braking distance.
        bound = min((1.0 - YAW_COUPLING_SHARE) * rate_max / delta,
                    angle_max / (VIABILITY_FACTOR * delta ** 2))
        acceleration = (min(authority[0], bound), min(authority[1], bound), authority[2])
        yaw_rate_max = YAW_COUPLING_SHARE * rate_max / math.sin(config.constraints.angle_max)
        emergency = tuple(EMERGENCY_SHARE * u / j for u, j in
                          zip(config.constraints.torque_max[:2], config.vehicle.inertia[:2]))
        share = None
        if config.actuator is not None:
            share = tuple(float(T / delta * -math.expm1(-delta / T)) for T in
                          np.broadcast_to(np.asarray(config.actuator.time_constant, float), 3))
        return cls(acceleration, emergency, angle_max, rate_max, yaw_rate_max,
                   np.array(design.K, dtype=float), np.array(config.vehicle.inertia, float),
                   np.array(config.constraints.torque_max, float), delta, share)

    def torque(self, model: PredictionModel, x, eta_d, d_hat=None, applied=None) -> np.ndarray:
        """The law's command at x (the first 6 entries: eta, eta_dot) for the set point
        eta_d (less d_hat), |u_i| <= u_max_i, finite. With the lag, applied is the motors'
        torque at the start of the sample (the estimate, without d_hat)."""
        x = np.asarray(x, dtype=float)
        u = _torque(self, model, x[:6], np.asarray(eta_d, dtype=float), d_hat)
        if self.lag_mean_share is None:
            return u
        return self.lag_command(u, np.asarray(applied, dtype=float))

    def lag_command(self, mean, applied) -> np.ndarray:
        """The command whose mean applied torque over the coming sample is `mean`, from the
        applied torque `applied` at its start, clipped to the box: over a held sample the lag
        tau' = (u - tau) / T gives the mean c tau_0 + (1 - c) u, c = lag_mean_share. The law
        chose its torque as if it acted at once; through a 72 ms lag at 10 ms only 7 % of a
        change acts on average over the sample, and the law's braking came seven samples
        late (docs/method.md §12.6)."""
        c = np.asarray(self.lag_mean_share)
        u = (mean - c * applied) / (1.0 - c)
        return np.clip(np.where(np.isnan(u), 0.0, u), -self.u_max, self.u_max)


def _upper_next_rate(p: float, v: float, a: float, delta: float, limit: float) -> float:
    """The largest next rate w that keeps the next angle p + delta (v + w) / 2 and its stopping
    point under braking a, that angle + w |w| / (2 a), at or below limit."""
    c = limit - p - 0.5 * delta * v
    if c >= 0.0:
        w = -0.5 * a * delta + math.sqrt(0.25 * a * a * delta * delta + 2.0 * a * c)
    else:
        w = 0.5 * (a * delta - math.sqrt(a * a * delta * delta - 8.0 * a * c))
    return min(w, 2.0 * (limit - p) / delta - v)


def _next_angle_rates(p: float, v: float, a: float, delta: float,
                      limit: float) -> tuple[float, float]:
    """The next rates that keep the next angle and its stopping point within +-limit."""
    return -_upper_next_rate(-p, -v, a, delta, limit), _upper_next_rate(p, v, a, delta, limit)


def _clip(value: float, low: float, high: float) -> float:
    return high if value > high else (low if value < low else value)


def _torque(law: FallbackLaw, model: PredictionModel, x: np.ndarray, eta_d: np.ndarray,
            d_hat) -> np.ndarray:
    v = x[3:]
    e = x - np.concatenate([eta_d, np.zeros(3)])
    a, delta = law.acceleration, law.delta
    w = np.zeros(3)
    # Yaw first: its next rate sets the coupling into the body rates.
    w[2] = _clip(v[2] + delta * float(law.K[2] @ e), -law.yaw_rate_max, law.yaw_rate_max)
    w[2] = _clip(w[2], v[2] - a[2] * delta, v[2] + a[2] * delta)
    # W at the angles predicted for the next sample: omega_i = W_ii w_i + the other terms.
    W_next = np.array(model.ctc_terms(np.concatenate([x[:3] + delta * v, v]))[0], dtype=float)
    for i in range(2):
        other = 1 - i
        coupling = W_next[i, 2] * w[2] + W_next[i, other] * v[other]
        rate_low = (-law.rate_max - coupling) / W_next[i, i]
        rate_high = (law.rate_max - coupling) / W_next[i, i]
        braking = a[i]
        low, high = _next_angle_rates(x[i], v[i], braking, delta, law.angle_max)
        if (max(low, rate_low, v[i] - braking * delta)
                > min(high, rate_high, v[i] + braking * delta)):
            # Outside the viable set of a: the same with the emergency braking.
            braking = law.emergency[i]
            low, high = _next_angle_rates(x[i], v[i], braking, delta, law.angle_max)
        if low > high:  # the angle cannot be kept (beyond its limit): the middle
            w[i] = 0.5 * (low + high)
        else:
            w[i] = _clip(v[i] + delta * float(law.K[i] @ e), low, high)
        # Priorities where not all can be met: the torque, then the rate, then the angle.
        w[i] = _clip(w[i], rate_low, rate_high)
        w[i] = _clip(w[i], v[i] - braking * delta, v[i] + braking * delta)
    mu = (w - v) / delta
    W, b = (np.array(m, dtype=float) for m in model.ctc_terms(x))
    b = b.ravel()
    u = law.inertia * (W @ mu) + b
    if d_hat is not None:
        u = u - d_hat
    # NaN only from a state far outside the model's domain (W singular): 0 then.
    return np.clip(np.where(np.isnan(u), 0.0, u), -law.u_max, law.u_max)


def in_viable_set(law: FallbackLaw, model: PredictionModel, x, emergency: bool = False) -> bool:
    """Is x in the law's viable set (docs/method.md §9): the angles, their stopping points under
    the braking a (the emergency braking with emergency=True) and the body rates within the
    tightened limits, the yaw rate within yaw_rate_max?"""
    x = np.asarray(x, dtype=float)
    omega = np.array(model.body_rates(x), dtype=float).ravel()
    braking = law.emergency if emergency else law.acceleration[:2]
    stops = [x[i] + x[3 + i] * abs(x[3 + i]) / (2.0 * braking[i]) for i in range(2)]
    return bool(max(abs(x[0]), abs(x[1]), abs(stops[0]), abs(stops[1])) <= law.angle_max
                and max(abs(omega[0]), abs(omega[1])) <= law.rate_max
                and abs(x[5]) <= law.yaw_rate_max)
