"""Controller configuration: a TOML file loaded into frozen, validated dataclasses.

The keys are a contract (other tools write such files), so an unknown key is an error, not
something to ignore. Every problem is reported as one ConfigError that names the key, the
value and the reason.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]*\Z")
TERMINAL_WEIGHTS = ("continuous", "discrete")
MOTOR_LAYOUTS = ("x",)
# Keys of earlier versions: a file that still uses one is told the new name.
RENAMED_KEYS = {"rti.multiplier_iterations": "rti.multiplier_steps"}
# The words [rti] max_work takes besides a number (problem/work_budget.py resolves them).
WORK_AUTO, WORK_NONE = "auto", "none"


class ConfigError(ValueError):
    """A configuration problem, with the key, the offending value and the reason."""

    def __init__(self, key: str, value: Any, reason: str, source: str | None = None):
        self.key, self.value, self.reason, self.source = key, value, reason, source
        where = f"{source}: " if source else ""
        shown = "(missing)" if value is _MISSING else repr(value)
        super().__init__(f"{where}{key} = {shown}: {reason}")


_MISSING = object()


def _key(kind: str, length: int = 0, rule=None, reason: str = "", words=()):
    """How a field is read from its TOML key: kind "number", "integer", "vector" (of `length`
    numbers) or "string"; `rule(value)` (each element of a vector) must hold, else `reason`.
    A number may also be given as one of `words` (strings that stand for a value)."""
    return {"kind": kind, "length": length, "rule": rule, "reason": reason, "words": words}


def _positive(reason="must be > 0"):
    return lambda v: v > 0, reason


def _within(low, high, reason):
    return lambda v: low <= v <= high, reason


@dataclass(frozen=True)
class Vehicle:
    inertia: tuple[float, float, float] = field(  # kg m^2, diagonal of J
        metadata=_key("vector", 3, *_positive()))


@dataclass(frozen=True)
class Constraints:
    angle_max_deg: float = field(  # |phi|, |theta| <= angle_max
        metadata=_key("number", 0, lambda v: 0 < v < 90, "must be in (0, 90)"))
    rate_max: float = field(  # rad/s, |omega_x|, |omega_y| <= rate_max
        metadata=_key("number", 0, *_positive()))
    torque_max: tuple[float, float, float] = field(  # N m, |u_i| <= torque_max_i
        metadata=_key("vector", 3, *_positive()))

    @property
    def angle_max(self) -> float:
        """phi_max of (4) in radians."""
        return math.radians(self.angle_max_deg)


@dataclass(frozen=True)
class ControllerSettings:
    sample_time: float = field(metadata=_key("number"))  # delta, s
    horizon_steps: int = field(metadata=_key("integer"))  # N; T_p = N * delta
    Q: tuple[float, ...] = field(metadata=_key("vector", 6))  # diagonal of Q (6)
    R: tuple[float, float, float] = field(metadata=_key("vector", 3))  # diagonal of R (3)
    K_angle: tuple[float, float, float] = field(  # K_phi, K_theta, K_psi of (8)
        metadata=_key("vector", 3))
    K_rate: tuple[float, float, float] = field(  # K_dphi, K_dtheta, K_dpsi of (8)
        metadata=_key("vector", 3))
    # "continuous" (37) or "discrete" (docs/method.md §7)
    terminal_weight: str = field(default="discrete", metadata=_key("string"))
    # The controller's terminal weight is this multiple of P (docs/method.md §7): >= 1 keeps
    # the terminal decrease condition, and pulls the plan into the terminal set, so that the
    # set's constraint is active, and its multiplier searched, on fewer steps.
    terminal_weight_scale: float = field(default=1.0, metadata=_key("number"))
    # Samples between the measurement and the torque computed from it taking effect (0 or 1):
    # with 1, the controller plans from the state predicted one sample ahead under the torque
    # still in flight (the previous one).
    input_delay_steps: int = field(default=0, metadata=_key("integer"))


@dataclass(frozen=True)
class RtiSettings:
    """Options of the SQP-RTI controller (optional [rti] table)."""

    # The budget of one step, fixed before flight (docs/method.md §8.11): linearizations, and
    # active-set iterations and multiplier steps summed over all the step's QPs.
    # QP subproblems per step at most (1 + relinearizations)
    max_linearizations: int = field(default=2, metadata=_key(
        "integer", 0, *_within(1, 20, "must be in [1, 20]")))
    # active-set iterations per step at most
    qp_max_iterations: int = field(default=60, metadata=_key(
        "integer", 0, *_within(1, 10000, "must be in [1, 10000]")))
    # Back-offs of the subproblem (docs/method.md §8.6): the angle and rate rows are tightened
    # to +-(1 - state_backoff) of their limits and the terminal set to eps^2 (1 -
    # terminal_backoff); the nonlinear check keeps the untightened limits. The default 4 %
    # keeps the plans a step flies when it runs out of work inside the limits (§8.11).
    state_backoff: float = field(default=4e-2, metadata=_key(
        "number", 0, lambda v: 0 <= v < 0.5, "must be in [0, 0.5)"))
    terminal_backoff: float = field(default=5e-2, metadata=_key(
        "number", 0, lambda v: 0 <= v < 0.5, "must be in [0, 0.5)"))
    # 1-D search steps on the ellipsoid multiplier per step at most
    multiplier_steps: int = field(default=3, metadata=_key(
        "integer", 0, *_within(1, 200, "must be in [1, 200]")))
    # work units per step at most (about 1,000 Cortex-M4F instructions each, docs/method.md
    # §8.11): every QP, iteration, multiplier step and relinearization is charged before it
    # runs, and runs only if the budget left covers it. "auto" (the default): the budget that
    # follows the horizon (problem/work_budget.py; 90 at N = 5, a slowest Cortex-M4F step of
    # at most about 149,000 instructions), which `attitude-nmpc design` prints with its
    # envelope; a number overrides it; "none": no work budget (with a warning), the count
    # limits above alone, which a lagged plant may need (examples/flight.toml)
    max_work: int | str = field(default=WORK_AUTO, metadata=_key(
        "integer", 0, *_within(30, 1000000, "must be in [30, 1000000] (below 30 a QP with its "
                               "multiplier and a few warm-start constraints does not fit)"),
        words=(WORK_AUTO, WORK_NONE)))
    # Exact-penalty (L1) weights of the relaxed subproblems, solved when the hard one is
    # infeasible (docs/method.md §8.10): per unit of state-bound violation (the slack, in
    # units of the bounds; STATE_SOFT only) and per unit of terminal violation
    # ((x_N - x_e)'S(x_N - x_e) / eps^2 - 1). The state bounds come first by construction:
    # they are relaxed only when they cannot be met.
    state_penalty: float = field(default=1e4, metadata=_key(
        "number", 0, lambda v: 0 < v <= 1e6, "must be in (0, 1e6]"))
    terminal_penalty: float = field(default=0.1, metadata=_key(
        "number", 0, lambda v: 0 < v <= 1e6, "must be in (0, 1e6]"))
    # The least-violation plan's recovery (STATE_SOFT, docs/method.md §8.10): the state rows
    # of stage k = 1..N may exceed their bounds by at most decay^(k-1) times the slack. 1 (the
    # default): the same violation allowed at every stage; below 1, a violation the plan
    # cannot avoid at once must shrink along the horizon: faster back within the limits under
    # model error, harsher on an actuator lag the model does not have.
    state_slack_decay: float = field(default=1.0, metadata=_key(
        "number", 0, lambda v: 0.01 <= v <= 1, "must be in [0.01, 1]"))


@dataclass(frozen=True)
class IpoptSettings:
    """Options passed to Ipopt by the python-ipopt reference and the Ipopt backend."""

    tol: float = field(default=1e-8, metadata=_key("number", 0, *_positive()))
    max_iter: int = field(default=200, metadata=_key(
        "integer", 0, lambda v: v >= 1, "must be >= 1"))
    print_level: int = field(default=0, metadata=_key(
        "integer", 0, *_within(0, 12, "must be in [0, 12]")))


@dataclass(frozen=True)
class Disturbance:
    """Optional [disturbance] table: an unknown, slowly varying body torque d that enters
    like the control torque, its bound, and the bandwidth of its estimator
    (design/estimator.py)."""

    # N m, |d_i| <= torque_max_i < constraints.torque_max_i
    torque_max: tuple[float, float, float] = field(metadata=_key("vector", 3))
    # rad/s: at the level hover the estimation error decays as exp(-bandwidth t).
    estimator_bandwidth: float = field(default=10.0, metadata=_key("number"))


@dataclass(frozen=True)
class Actuator:
    """Optional [actuator] table: the first-order lag from the commanded to the applied body
    torque, tau_dot = (u - tau) / T, per axis (problem/model.py puts tau in the prediction
    state)."""

    time_constant: tuple[float, float, float]  # s, T per axis (roll, pitch, yaw), > 0

    def sample_factor(self, sample_time: float) -> np.ndarray:
        """a = exp(-delta / T) per axis: the exact lag over a held sample, tau <- a tau +
        (1 - a) u (the controllers' estimate, and the C's LAG_FACTOR, use this one value)."""
        return np.exp(-sample_time / np.asarray(self.time_constant, dtype=float))


# A motor slower than this is not an attitude actuator: a clear error instead of a design
# whose terminal set the certificates would reject with less telling numbers.
ACTUATOR_TIME_CONSTANT_MAX = 10.0  # s


def _read_actuator(table: "_Table") -> Actuator:
    key = table.key("time_constant")
    raw = table.get("time_constant")
    if isinstance(raw, list):
        values = _vector(key, raw, 3, table.source)
        keys = [f"{key}[{i}]" for i in range(3)]
    else:
        values = (_number(key, raw, table.source),) * 3
        keys = [key] * 3
    for element_key, v in zip(keys, values):
        _check(v > 0, element_key, v, "must be > 0 (s)", table.source)
        _check(v <= ACTUATOR_TIME_CONSTANT_MAX, element_key, v,
               f"must be <= {ACTUATOR_TIME_CONSTANT_MAX:g} s", table.source)
    table.reject_unknown()
    return Actuator(tuple(values))


@dataclass(frozen=True)
class Motors:
    """Optional [motors] table: the vehicle's four motors, from which the torque boxes (5)
    are derived (derive_torque_boxes, below) and the motor-level plant is built
    (simulation/motor_plant.py)."""

    layout: str = field(metadata=_key("string"))  # "x": MOTOR_LAYOUTS
    arm_length: float = field(metadata=_key("number", 0, *_positive()))  # m, motor to centre
    thrust_max: float = field(metadata=_key("number", 0, *_positive()))  # N per motor
    # m: the yaw (drag) torque per newton of a motor's thrust
    thrust_to_torque: float = field(metadata=_key("number", 0, *_positive()))
    mass: float = field(metadata=_key("number", 0, *_positive()))  # kg, the whole vehicle
    # the share of the hover headroom kept for the collective (altitude) thrust
    collective_reserve: float = field(metadata=_key(
        "number", 0, lambda v: 0 <= v < 1, "must be in [0, 1)"))


# -- the torque boxes of a [motors] table ------------------------------------------------
# The per-axis torque boxes (5) that four motors in the X layout can always deliver, from the
# [motors] table (Motors): the derivation that examples/crazyflie.toml used to do by
# hand in a comment.
#
# The Crazyflie firmware's power distribution in force-torque mode
# (src/modules/src/power_distribution_quadrotor.c, bitcraze/crazyflie-firmware at 2a18fc2)
# gives motor i the thrust T/4 + s_x,i dT_x + s_y,i dT_y + s_z,i dT_z (signs +-1), with
# dT_x = tau_x / (4 a), dT_y = tau_y / (4 a), dT_z = tau_z / (4 k): a = arm_length / sqrt(2) is
# each motor's lever about the roll and pitch axes, k = thrust_to_torque the yaw (drag) torque
# per newton of thrust. Each motor is then clipped to [0, thrust_max].
#
# At the hover thrust T_h = mass g / 4 per motor, the thrust a motor can gain or lose without
# clipping is the headroom min(T_h, thrust_max - T_h). A share `collective_reserve` of it is
# kept for the collective (altitude) thrust; the rest, the usable headroom, is split between the
# three axes (AXIS_SHARES) so that all three can be at their bound at once with no motor
# clipped. The boxes are rounded down to two significant digits (ROUNDED_DIGITS): still within
# what the motors deliver, and the same figures whatever the last bits of the constants.
# m/s^2, the firmware's GRAVITY_MAGNITUDE (src/utils/interface/physicalConstants.h)
GRAVITY = 9.81
X_LEVER = 1.0 / math.sqrt(2.0)  # a / arm_length in the X layout (the firmware: 0.707106781)
# Shares of the usable headroom: roll, pitch, yaw. Roll and pitch alike; yaw, whose torque per
# newton is about 5 times smaller and whose inertia is about twice as large, takes a little
# less than each. 0.3775 / 0.3775 / 0.245 is the split of the hand derivation that
# examples/crazyflie.toml and crazyflie_thrust_upgrade.toml flew with (0.0146 / 0.0146 /
# 0.0093 N of 0.0391 N, and 0.0238 / 0.0238 / 0.0155 N of 0.0638 N, rounded): it gives their
# boxes [1.9e-3, 1.9e-3, 2.6e-4] and [3.1e-3, 3.1e-3, 3.2e-4] N m again.
AXIS_SHARES = (0.3775, 0.3775, 0.245)
ROUNDED_DIGITS = 2
AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class TorqueBoxes:
    """Every intermediate figure of the derivation (SI units), for the report and the checks."""

    lever: float  # m, a: each motor's lever about the roll and pitch axes
    hover_thrust: float  # N per motor, T_h = mass g / 4
    headroom: float  # N per motor, min(T_h, thrust_max - T_h)
    usable: float  # N per motor, (1 - collective_reserve) headroom
    thrust_per_axis: tuple[float, float, float]  # N per motor, dT of each axis at its bound
    torque_per_newton: tuple[float, float, float]  # m: 4 a, 4 a, 4 k (torque per dT)
    exact: tuple[float, float, float]  # N m, what the split delivers, unrounded
    boxes: tuple[float, float, float]  # N m, exact rounded down: the default torque_max


def round_down(value: float, digits: int = ROUNDED_DIGITS) -> float:
    """value > 0 rounded toward zero to `digits` significant digits, as the decimal literal
    (1.9205e-3 -> 1.9e-3, the float that the TOML text "1.9e-3" reads as)."""
    exponent = math.floor(math.log10(value)) - (digits - 1)
    # 1e-9: a value whose decimal form is exactly at a step (2.6e-4 computed as
    # 2.5999999999e-4) is not taken a step lower.
    mantissa = math.floor(value / 10.0**exponent * (1 + 1e-9))
    return float(f"{mantissa}e{exponent}")


def derive_torque_boxes(motors: "Motors") -> TorqueBoxes:
    """The torque boxes of a [motors] table (layout "x"); see the comment above TorqueBoxes."""
    lever = X_LEVER * motors.arm_length
    hover = motors.mass * GRAVITY / 4.0
    headroom = min(hover, motors.thrust_max - hover)
    usable = (1.0 - motors.collective_reserve) * headroom
    per_axis = tuple(share * usable for share in AXIS_SHARES)
    per_newton = (4.0 * lever, 4.0 * lever, 4.0 * motors.thrust_to_torque)
    exact = tuple(dt * m for dt, m in zip(per_axis, per_newton))
    return TorqueBoxes(lever, hover, headroom, usable, per_axis, per_newton, exact,
                       tuple(round_down(t) for t in exact))


@dataclass(frozen=True)
class Config:
    name: str
    vehicle: Vehicle
    constraints: Constraints
    controller: ControllerSettings
    rti: RtiSettings = field(default_factory=RtiSettings)
    ipopt: IpoptSettings = field(default_factory=IpoptSettings)
    source: str | None = None
    disturbance: Disturbance | None = None  # None: no [disturbance] table, the nominal design
    actuator: Actuator | None = None  # None: no [actuator] table, the torque acts at once
    motors: Motors | None = None  # None: no [motors] table, torque_max given

    def with_changes(self, **controller_changes: Any) -> "Config":
        """A copy with some [controller] values changed (validated like a file)."""
        settings = replace(self.controller, **controller_changes)
        _validate_controller(settings, self.source)
        if self.disturbance is not None:  # its bandwidth is bounded by the sample time
            _validate_disturbance(self.disturbance, self.constraints, settings, self.source)
        return replace(self, controller=settings)


def _number(key, value, source, *, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if integer else "a number"
        raise ConfigError(key, value, f"expected {kind}", source)
    if integer and not isinstance(value, int):
        raise ConfigError(key, value, "expected an integer", source)
    if not math.isfinite(value):
        raise ConfigError(key, value, "expected a finite number", source)
    return int(value) if integer else float(value)


def _vector(key, value, length, source):
    if not isinstance(value, list):
        raise ConfigError(key, value, f"expected a list of {length} numbers", source)
    if len(value) != length:
        raise ConfigError(key, value, f"expected {length} numbers, got {len(value)}", source)
    return tuple(_number(f"{key}[{i}]", v, source) for i, v in enumerate(value))


def _check(condition, key, value, reason, source):
    if not condition:
        raise ConfigError(key, value, reason, source)


class _Table:
    """Reads keys from one TOML table, and afterwards rejects any key it was not asked for."""

    def __init__(self, data: dict, prefix: str, source: str | None):
        self.data, self.prefix, self.source, self.used = data, prefix, source, set()

    def key(self, name):
        return f"{self.prefix}{name}"

    def get(self, name, default=_MISSING):
        self.used.add(name)
        if name in self.data:
            return self.data[name]
        if default is _MISSING:
            raise ConfigError(self.key(name), _MISSING, "required key is missing", self.source)
        return default

    def table(self, name, required=True):
        value = self.get(name, _MISSING if required else {})
        if not isinstance(value, dict):
            raise ConfigError(self.key(name), value, "expected a table", self.source)
        return _Table(value, f"{self.key(name)}.", self.source)

    def reject_unknown(self):
        for name in self.data:
            if name not in self.used:
                renamed = RENAMED_KEYS.get(self.key(name))
                raise ConfigError(self.key(name), self.data[name],
                                  f"renamed to {renamed}" if renamed else "unknown key",
                                  self.source)

    def read(self, cls):
        """An instance of the dataclass cls, each field read as its metadata (_key) says,
        its rule checked; then no other key may be in the table."""
        values = {}
        for f in fields(cls):
            spec, key = f.metadata, self.key(f.name)
            default = f.default if f.default is not MISSING else _MISSING
            raw = self.get(f.name, default)
            if isinstance(raw, str) and spec["words"] and spec["kind"] != "string":
                words = ", ".join(repr(w) for w in spec["words"])
                _check(raw in spec["words"], key, raw, f"expected a number or one of {words}",
                       self.source)
                values[f.name] = raw
                continue
            if spec["kind"] == "vector":
                value = _vector(key, raw, spec["length"], self.source)
                elements = [(f"{key}[{i}]", v) for i, v in enumerate(value)]
            elif spec["kind"] == "string":
                _check(isinstance(raw, str), key, raw, "expected a string", self.source)
                value, elements = raw, []
            else:
                value = _number(key, raw, self.source, integer=spec["kind"] == "integer")
                elements = [(key, value)]
            for element_key, v in elements if spec["rule"] else []:
                _check(spec["rule"](v), element_key, v, spec["reason"], self.source)
            values[f.name] = value
        self.reject_unknown()
        return cls(**values)


def _validate_controller(c: ControllerSettings, source):
    k = "controller."
    _check(c.sample_time > 0, k + "sample_time", c.sample_time, "must be > 0", source)
    _check(c.horizon_steps >= 1, k + "horizon_steps", c.horizon_steps, "must be >= 1", source)
    _check(c.horizon_steps <= 200, k + "horizon_steps", c.horizon_steps, "must be <= 200",
           source)
    for name in ("Q", "R"):
        for i, v in enumerate(getattr(c, name)):
            _check(v > 0, f"{k}{name}[{i}]", v, "must be > 0", source)
    for name in ("K_angle", "K_rate"):
        for i, v in enumerate(getattr(c, name)):
            _check(v < 0, f"{k}{name}[{i}]", v, "must be < 0 (the gains of (8) are negative)",
                   source)
    _check(c.terminal_weight in TERMINAL_WEIGHTS, k + "terminal_weight", c.terminal_weight,
           f"must be one of {', '.join(repr(w) for w in TERMINAL_WEIGHTS)}", source)
    _check(1 <= c.terminal_weight_scale <= 1e6, k + "terminal_weight_scale",
           c.terminal_weight_scale,
           "must be in [1, 1e6] (below 1 the terminal decrease condition can fail)", source)
    _check(c.input_delay_steps in (0, 1), k + "input_delay_steps", c.input_delay_steps,
           "must be 0 or 1", source)


def _validate_disturbance(d: Disturbance, constraints: Constraints,
                          controller: ControllerSettings, source):
    k = "disturbance."
    for i, (bound, limit) in enumerate(zip(d.torque_max, constraints.torque_max)):
        _check(bound >= 0, f"{k}torque_max[{i}]", bound, "must be >= 0", source)
        _check(bound < limit, f"{k}torque_max[{i}]", bound,
               f"must be below constraints.torque_max[{i}] = {limit!r} (the torque left for "
               "control, torque_max - disturbance.torque_max, must be > 0)", source)
    nyquist = math.pi / controller.sample_time
    _check(0 < d.estimator_bandwidth <= nyquist, k + "estimator_bandwidth",
           d.estimator_bandwidth,
           f"must be in (0, pi / controller.sample_time] = (0, {nyquist:.6g}] rad/s", source)


def _with_motor_torque_max(constraints: dict, motors: Motors, source) -> dict:
    """The [constraints] table with torque_max: the motors' derived boxes when it is not
    given; when it is, each element must be within what the motors can always deliver."""
    _check(motors.layout in MOTOR_LAYOUTS, "motors.layout", motors.layout,
           f"must be one of {', '.join(repr(v) for v in MOTOR_LAYOUTS)} (the X quadrotor of "
           "the Crazyflie firmware's power distribution)", source)
    hover = motors.mass * GRAVITY / 4
    _check(hover < motors.thrust_max, "motors.mass", motors.mass,
           f"the hover thrust per motor, mass g / 4 = {hover:.6g} N, must be below "
           f"motors.thrust_max = {motors.thrust_max!r} N", source)
    derived = derive_torque_boxes(motors)
    if "torque_max" not in constraints:
        return {**constraints, "torque_max": list(derived.boxes)}
    given = _vector("constraints.torque_max", constraints["torque_max"], 3, source)
    for i, (value, limit) in enumerate(zip(given, derived.exact)):
        _check(value <= limit, f"constraints.torque_max[{i}]", value,
               f"beyond what the motors can always deliver about the {AXES[i]} "
               f"axis: {value:.6g} N m > {limit:.6g} N m ([motors], attitude-nmpc design "
               "shows the derivation)", source)
    return constraints


def parse_config(data: dict, source: str | None = None) -> Config:
    """Validate a TOML document (already parsed) into a Config."""
    top = _Table(data, "", source)
    name = top.get("name")
    _check(isinstance(name, str) and NAME_PATTERN.match(name), "name", name,
           "must match [a-z][a-z0-9_]* (it is the C prefix)", source)
    vehicle = top.table("vehicle").read(Vehicle)
    motors = top.table("motors").read(Motors) if "motors" in data else None
    constraints_table = top.table("constraints")
    if motors is not None:  # torque_max becomes optional: the motors' boxes by default
        constraints_table.data = _with_motor_torque_max(constraints_table.data, motors, source)
    constraints = constraints_table.read(Constraints)
    controller = top.table("controller").read(ControllerSettings)
    _validate_controller(controller, source)
    rti = top.table("rti", required=False).read(RtiSettings)
    ipopt = top.table("ipopt", required=False).read(IpoptSettings)
    disturbance = None
    if "disturbance" in data:
        disturbance = top.table("disturbance").read(Disturbance)
        _validate_disturbance(disturbance, constraints, controller, source)
    actuator = _read_actuator(top.table("actuator")) if "actuator" in data else None
    top.reject_unknown()
    return Config(name, vehicle, constraints, controller, rti, ipopt, source, disturbance,
                  actuator, motors)


def load_config(path: str | Path) -> Config:
    """Read and validate a TOML configuration file."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError("(file)", source, f"cannot read the file: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("(file)", source, f"not valid TOML: {exc}") from None
    return parse_config(data, source)
