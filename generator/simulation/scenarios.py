"""Set-point sequences eta_d for closed-loop runs: `paper`, `steps`, `jumps`, or a user CSV file.

Every scenario is piecewise constant: rows (t_i, eta_d,i), each holding from t_i until the
next row (the last one forever). The set point of step k is that of the last row with
t_i <= k delta.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from attitude_nmpc.config import Config

SCENARIO_NAMES = ("paper", "steps", "jumps")
PAPER_DURATION = 15.0  # s: 1500 steps of 10 ms, as in Section 5
PAPER_HOLD = 0.1  # s: the zero-order hold of the reference (Fig. 1, docs/method.md §6 item 7)
PAPER_FRACTION = 0.8  # the smooth reference stays within +-80 % of the angle limit
STEPS_HOLD = 1.0  # s: each set point of `steps` holds this long
FILE_TAIL = 1.0  # s: by default a set-point file runs until its last row's t plus this
SETPOINT_HEADER = ("t", "phi_d", "theta_d", "psi_d")

# `paper`: per axis, sines (relative amplitude, frequency in Hz, phase in rad). The
# amplitudes of an axis sum to 1: roll and pitch never leave +-PAPER_FRACTION * angle_max,
# yaw +-PAPER_YAW_AMPLITUDE. The phases are zero so that the reference starts at the level
# rest state. Yaw has no limit in (4); 30 deg makes its rate large enough to couple into
# omega_x and omega_y through W(eta), which is what makes the terminal set hard to reach
# (design notes), while the problem stays feasible at every step for the paper's vehicle.
PAPER_YAW_AMPLITUDE = math.radians(30.0)
PAPER_SINES = (
    ((0.6, 0.20, 0.0), (0.4, 0.53, 0.0)),  # phi_d
    ((0.5, 0.13, 0.0), (0.5, 0.41, 0.0)),  # theta_d
    ((0.7, 0.09, 0.0), (0.3, 0.31, 0.0)),  # psi_d
)

# `steps`: set points as fractions of angle_max (roll, pitch) and of PAPER_YAW_AMPLITUDE
# (yaw), each held STEPS_HOLD seconds. They include jumps over nearly the whole range
# (-0.95 -> +0.95 angle_max on phi and on theta, together and separately), yaw jumps of up to
# 48 deg, and returns to level.
STEPS_FRACTIONS = (
    (0.0, 0.0, 0.0),
    (0.5, 0.0, 0.0),
    (0.5, -0.5, 0.0),
    (0.0, 0.0, 0.8),
    (-0.95, 0.0, 0.0),
    (0.95, 0.0, 0.0),
    (0.95, 0.95, -0.8),
    (-0.95, -0.95, 0.8),
    (0.0, 0.0, 0.0),
    (0.0, -0.95, 0.0),
    (0.0, 0.95, 0.0),
    (0.3, -0.7, -0.5),
    (-0.8, 0.6, 0.0),
    (0.95, -0.95, 0.0),
    (0.0, 0.0, 0.0),
)

# `jumps`: the worst case of issue 11, set points that jump every JUMPS_HOLD seconds across the
# envelope, all axes together. Roll and pitch alternate in sign with magnitudes in
# [JUMPS_ANGLE_LOW, JUMPS_FRACTION] of angle_max, roll at JUMPS_FRACTION on odd set points and
# pitch on even ones (so every jump crosses nearly the whole range on one axis); yaw alternates
# in sign with |psi_d| in [JUMPS_YAW_LOW, JUMPS_YAW_HIGH] rad, so each yaw jump is 3 to 6 rad.
# Deterministic: drawn once from a fixed seed.
JUMPS_HOLD = 0.5  # s
JUMPS_DURATION = 15.0  # s: 30 set points, 1500 steps of 10 ms
JUMPS_FRACTION = 0.95
JUMPS_ANGLE_LOW = 0.5
JUMPS_YAW_LOW, JUMPS_YAW_HIGH = 1.5, 3.0  # rad
JUMPS_SEED = 11


class SetpointError(ValueError):
    """A malformed set-point file, with the file name and the line number."""

    def __init__(self, path, line: int | None, reason: str):
        self.path, self.line, self.reason = str(path), line, reason
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class Scenario:
    """A piecewise-constant set-point sequence sampled every `sample_time` seconds."""

    name: str
    sample_time: float
    times: np.ndarray  # s, strictly increasing, times[0] = 0
    setpoints: np.ndarray  # rad, one row [phi_d, theta_d, psi_d] per time
    length: int  # steps of a run by default

    def eta_d(self, k: int) -> np.ndarray:
        """The set point of step k (time k * sample_time)."""
        t = k * self.sample_time
        # A row at t_i = k delta must hold from step k although k * delta may round below t_i.
        i = int(np.searchsorted(self.times, t + 1e-9 * self.sample_time, side="right")) - 1
        return self.setpoints[max(i, 0)].copy()

    def eta_d_sequence(self, steps: int) -> np.ndarray:
        """eta_d for the steps 0 .. steps-1, one row each."""
        return np.array([self.eta_d(k) for k in range(steps)]).reshape(steps, 3)


def _steps_for(duration: float, sample_time: float) -> int:
    return int(round(duration / sample_time))


def paper(config: Config, steps: int | None = None) -> Scenario:
    """Fig. 1-like: sums of sines within +-80 % of angle_max (yaw +-30 deg), held for 0.1 s.

    Covers PAPER_DURATION by default, or `steps` samples if that is longer."""
    dt = config.controller.sample_time
    length = _steps_for(PAPER_DURATION, dt)
    duration = max(length, steps or 0) * dt
    times = np.arange(0.0, duration + PAPER_HOLD, PAPER_HOLD)
    # arange's last point is exact enough: rows past the end of the run are never read.
    angle = PAPER_FRACTION * config.constraints.angle_max
    setpoints = np.column_stack([
        scale * sum(a * np.sin(2 * math.pi * f * times + p) for a, f, p in axis)
        for scale, axis in zip((angle, angle, PAPER_YAW_AMPLITUDE), PAPER_SINES)])
    return Scenario("paper", dt, times, setpoints, length)


def steps(config: Config) -> Scenario:
    """Set-point jumps, up to nearly the full angle range, each held STEPS_HOLD seconds."""
    dt = config.controller.sample_time
    times = STEPS_HOLD * np.arange(len(STEPS_FRACTIONS))
    angle = config.constraints.angle_max
    setpoints = np.array(STEPS_FRACTIONS, dtype=float) * [angle, angle, PAPER_YAW_AMPLITUDE]
    return Scenario("steps", dt, times, setpoints,
                    _steps_for(STEPS_HOLD * len(STEPS_FRACTIONS), dt))


def jumps(config: Config) -> Scenario:
    """Set points jumping every JUMPS_HOLD s: roll/pitch to +-95 % of the limit, yaw by 3-6 rad."""
    dt = config.controller.sample_time
    count = _steps_for(JUMPS_DURATION, JUMPS_HOLD)
    rng = np.random.default_rng(JUMPS_SEED)
    sign = np.where(np.arange(count) % 2 == 0, 1.0, -1.0)
    roll = sign * rng.uniform(JUMPS_ANGLE_LOW, JUMPS_FRACTION, count)
    pitch = -sign * rng.uniform(JUMPS_ANGLE_LOW, JUMPS_FRACTION, count)
    yaw = sign * rng.uniform(JUMPS_YAW_LOW, JUMPS_YAW_HIGH, count)
    roll[1::2] = sign[1::2] * JUMPS_FRACTION
    pitch[0::2] = -sign[0::2] * JUMPS_FRACTION
    angle = config.constraints.angle_max
    setpoints = np.column_stack([roll * angle, pitch * angle, yaw])
    setpoints[0] = 0.0  # from the level rest state, as the other scenarios
    times = JUMPS_HOLD * np.arange(count)
    return Scenario("jumps", dt, times, setpoints, _steps_for(JUMPS_DURATION, dt))


def by_name(name: str, config: Config, steps_wanted: int | None = None) -> Scenario:
    """A built-in scenario; `steps_wanted` lets `paper` extend its smooth reference."""
    if name == "paper":
        return paper(config, steps_wanted)
    if name == "steps":
        return steps(config)
    if name == "jumps":
        return jumps(config)
    raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIO_NAMES)}")


def _parse_number(text: str, column: str, path, line: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SetpointError(path, line, f"{column} = {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise SetpointError(path, line, f"{column} = {text.strip()!r} is not finite")
    return value


def from_csv(path, config: Config) -> Scenario:
    """Read a set-point file: header `t,phi_d,theta_d,psi_d` (s, rad), one row per change.

    Blank lines are ignored and spaces around fields are allowed. Each row holds from its t
    until the next row; t starts at 0 and strictly increases; |phi_d| and |theta_d| must be
    below the angle limit (the problem (11)-(12) needs (|phi_d|, |theta_d|) < phi_max).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise SetpointError(path, None, f"cannot read the file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise SetpointError(path, None, "not a UTF-8 text file") from None
    rows = [(n, line) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]
    expected = ",".join(SETPOINT_HEADER)
    if not rows:
        raise SetpointError(path, 1, f"empty file; expected the header {expected}")
    header_line, header = rows[0]
    if tuple(f.strip() for f in header.split(",")) != SETPOINT_HEADER:
        raise SetpointError(path, header_line,
                            f"bad header {header.strip()!r}; expected {expected}")
    if len(rows) == 1:
        raise SetpointError(path, header_line + 1, "no set-point rows after the header")

    angle_max = config.constraints.angle_max
    times, setpoints = [], []
    for line_no, line in rows[1:]:
        fields = line.split(",")
        if len(fields) != len(SETPOINT_HEADER):
            raise SetpointError(path, line_no, f"expected {len(SETPOINT_HEADER)} comma-separated "
                                f"values ({expected}), got {len(fields)}")
        t, phi_d, theta_d, psi_d = (_parse_number(f, c, path, line_no)
                                    for f, c in zip(fields, SETPOINT_HEADER))
        if t < 0:
            raise SetpointError(path, line_no, f"t = {t!r} is negative")
        if not times and t != 0:
            raise SetpointError(path, line_no, f"the first row must have t = 0, got {t!r}")
        if times and t <= times[-1]:
            raise SetpointError(path, line_no, f"t = {t!r} does not increase (previous row: "
                                f"t = {times[-1]!r})")
        for column, value in (("phi_d", phi_d), ("theta_d", theta_d)):
            if abs(value) >= angle_max:
                raise SetpointError(
                    path, line_no, f"|{column}| = {abs(value)!r} rad "
                    f"({math.degrees(abs(value)):.6g} deg) is not below the angle limit "
                    f"{angle_max!r} rad ({config.constraints.angle_max_deg:g} deg)")
        times.append(t)
        setpoints.append((phi_d, theta_d, psi_d))

    dt = config.controller.sample_time
    length = max(1, math.ceil((times[-1] + FILE_TAIL) / dt - 1e-9))
    return Scenario(f"setpoints:{path.name}", dt, np.array(times), np.array(setpoints), length)
