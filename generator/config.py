"""Controller configuration: a TOML file loaded into frozen, validated dataclasses.

The keys are a contract (other tools write such files), so an unknown key is an error, not
something to ignore. Every problem is reported as one ConfigError that names the key, the
value and the reason.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]*\Z")
TERMINAL_WEIGHTS = ("continuous", "discrete")


class ConfigError(ValueError):
    """A configuration problem, with the key, the offending value and the reason."""

    def __init__(self, key: str, value: Any, reason: str, source: str | None = None):
        self.key, self.value, self.reason, self.source = key, value, reason, source
        where = f"{source}: " if source else ""
        shown = "(missing)" if value is _MISSING else repr(value)
        super().__init__(f"{where}{key} = {shown}: {reason}")


_MISSING = object()


@dataclass(frozen=True)
class Vehicle:
    inertia: tuple[float, float, float]  # kg m^2, diagonal of J


@dataclass(frozen=True)
class Constraints:
    angle_max_deg: float  # |phi|, |theta| <= angle_max
    rate_max: float  # rad/s, |omega_x|, |omega_y| <= rate_max
    torque_max: tuple[float, float, float]  # N m, |u_i| <= torque_max_i

    @property
    def angle_max(self) -> float:
        """phi_max of (4) in radians."""
        return math.radians(self.angle_max_deg)


@dataclass(frozen=True)
class ControllerSettings:
    sample_time: float  # delta, s
    horizon_steps: int  # N; T_p = N * delta
    Q: tuple[float, ...]  # diagonal of Q (6)
    R: tuple[float, float, float]  # diagonal of R (3)
    K_angle: tuple[float, float, float]  # K_phi, K_theta, K_psi of (8)
    K_rate: tuple[float, float, float]  # K_dphi, K_dtheta, K_dpsi of (8)
    terminal_weight: str = "discrete"  # "continuous" (37) or "discrete" (errata 10)
    # Samples between the measurement and the torque computed from it taking effect (0 or 1):
    # with 1, the controller plans from the state predicted one sample ahead under the torque
    # still in flight (the previous one).
    input_delay_steps: int = 0


@dataclass(frozen=True)
class RtiSettings:
    """Options of the SQP-RTI controller (optional [rti] table)."""

    # The budget of one step, fixed before flight (docs/method.md §8.11): linearizations, and
    # active-set iterations and multiplier steps summed over all the step's QPs.
    max_linearizations: int = 5  # QP subproblems per step at most (1 + relinearizations)
    qp_max_iterations: int = 60  # active-set iterations per step at most
    terminal_backoff: float = 1e-3  # the subproblem uses eps^2 (1 - backoff)
    multiplier_iterations: int = 4  # 1-D search steps on the ellipsoid multiplier per step
    # Exact-penalty (L1) weights of the relaxed subproblems, solved when the hard one is
    # infeasible (docs/method.md §8.10): per unit of state-bound violation (the slack, in
    # units of the bounds; STATE_SOFT only) and per unit of terminal violation
    # ((x_N - x_e)'S(x_N - x_e) / eps^2 - 1). The state bounds come first by construction:
    # they are relaxed only when they cannot be met.
    state_penalty: float = 1e4
    terminal_penalty: float = 0.1


@dataclass(frozen=True)
class IpoptSettings:
    """Options passed to Ipopt by the python-ipopt reference and the Ipopt backend."""

    tol: float = 1e-8
    max_iter: int = 200
    print_level: int = 0


@dataclass(frozen=True)
class Disturbance:
    """Optional [disturbance] table: an unknown, slowly varying body torque d that enters
    like the control torque, its bound, and the bandwidth of its estimator (estimator.py)."""

    torque_max: tuple[float, float, float]  # N m, |d_i| <= torque_max_i < constraints.torque_max_i
    # rad/s: at the level hover the estimation error decays as exp(-bandwidth t).
    estimator_bandwidth: float = 10.0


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
                raise ConfigError(self.key(name), self.data[name], "unknown key", self.source)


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


def _parse_disturbance(top: _Table, constraints: Constraints, controller: ControllerSettings,
                       source) -> Disturbance | None:
    if "disturbance" not in top.data:
        return None
    t = top.table("disturbance")
    default = Disturbance((0.0, 0.0, 0.0))
    disturbance = Disturbance(
        torque_max=_vector(t.key("torque_max"), t.get("torque_max"), 3, source),
        estimator_bandwidth=_number(t.key("estimator_bandwidth"),
                                    t.get("estimator_bandwidth",
                                          default.estimator_bandwidth), source),
    )
    t.reject_unknown()
    _validate_disturbance(disturbance, constraints, controller, source)
    return disturbance


def parse_config(data: dict, source: str | None = None) -> Config:
    """Validate a TOML document (already parsed) into a Config."""
    top = _Table(data, "", source)
    name = top.get("name")
    _check(isinstance(name, str) and NAME_PATTERN.match(name), "name", name,
           "must match [a-z][a-z0-9_]* (it is the C prefix)", source)

    t = top.table("vehicle")
    inertia = _vector(t.key("inertia"), t.get("inertia"), 3, source)
    for i, v in enumerate(inertia):
        _check(v > 0, f"vehicle.inertia[{i}]", v, "must be > 0", source)
    t.reject_unknown()
    vehicle = Vehicle(inertia)

    t = top.table("constraints")
    angle = _number(t.key("angle_max_deg"), t.get("angle_max_deg"), source)
    _check(0 < angle < 90, t.key("angle_max_deg"), angle, "must be in (0, 90)", source)
    rate = _number(t.key("rate_max"), t.get("rate_max"), source)
    _check(rate > 0, t.key("rate_max"), rate, "must be > 0", source)
    torque = _vector(t.key("torque_max"), t.get("torque_max"), 3, source)
    for i, v in enumerate(torque):
        _check(v > 0, f"constraints.torque_max[{i}]", v, "must be > 0", source)
    t.reject_unknown()
    constraints = Constraints(angle, rate, torque)

    t = top.table("controller")
    weight = t.get("terminal_weight", "discrete")
    _check(isinstance(weight, str), t.key("terminal_weight"), weight, "expected a string",
           source)
    controller = ControllerSettings(
        sample_time=_number(t.key("sample_time"), t.get("sample_time"), source),
        horizon_steps=_number(t.key("horizon_steps"), t.get("horizon_steps"), source,
                              integer=True),
        Q=_vector(t.key("Q"), t.get("Q"), 6, source),
        R=_vector(t.key("R"), t.get("R"), 3, source),
        K_angle=_vector(t.key("K_angle"), t.get("K_angle"), 3, source),
        K_rate=_vector(t.key("K_rate"), t.get("K_rate"), 3, source),
        terminal_weight=weight,
        input_delay_steps=_number(t.key("input_delay_steps"), t.get("input_delay_steps", 0),
                                  source, integer=True),
    )
    t.reject_unknown()
    _validate_controller(controller, source)

    t = top.table("rti", required=False)
    d = RtiSettings()
    rti = RtiSettings(
        max_linearizations=_number(t.key("max_linearizations"),
                                   t.get("max_linearizations", d.max_linearizations), source,
                                   integer=True),
        qp_max_iterations=_number(t.key("qp_max_iterations"),
                                  t.get("qp_max_iterations", d.qp_max_iterations), source,
                                  integer=True),
        terminal_backoff=_number(t.key("terminal_backoff"),
                                 t.get("terminal_backoff", d.terminal_backoff), source),
        multiplier_iterations=_number(t.key("multiplier_iterations"),
                                      t.get("multiplier_iterations", d.multiplier_iterations),
                                      source, integer=True),
        state_penalty=_number(t.key("state_penalty"), t.get("state_penalty", d.state_penalty),
                              source),
        terminal_penalty=_number(t.key("terminal_penalty"),
                                 t.get("terminal_penalty", d.terminal_penalty), source),
    )
    t.reject_unknown()
    _check(1 <= rti.max_linearizations <= 20, "rti.max_linearizations", rti.max_linearizations,
           "must be in [1, 20]", source)
    _check(1 <= rti.qp_max_iterations <= 10000, "rti.qp_max_iterations", rti.qp_max_iterations,
           "must be in [1, 10000]", source)
    _check(0 <= rti.terminal_backoff < 0.5, "rti.terminal_backoff", rti.terminal_backoff,
           "must be in [0, 0.5)", source)
    _check(1 <= rti.multiplier_iterations <= 200, "rti.multiplier_iterations",
           rti.multiplier_iterations, "must be in [1, 200]", source)
    for key in ("state_penalty", "terminal_penalty"):
        value = getattr(rti, key)
        _check(0 < value <= 1e6, f"rti.{key}", value, "must be in (0, 1e6]", source)

    t = top.table("ipopt", required=False)
    d = IpoptSettings()
    ipopt = IpoptSettings(
        tol=_number(t.key("tol"), t.get("tol", d.tol), source),
        max_iter=_number(t.key("max_iter"), t.get("max_iter", d.max_iter), source, integer=True),
        print_level=_number(t.key("print_level"), t.get("print_level", d.print_level), source,
                            integer=True),
    )
    t.reject_unknown()
    _check(ipopt.tol > 0, "ipopt.tol", ipopt.tol, "must be > 0", source)
    _check(ipopt.max_iter >= 1, "ipopt.max_iter", ipopt.max_iter, "must be >= 1", source)
    _check(0 <= ipopt.print_level <= 12, "ipopt.print_level", ipopt.print_level,
           "must be in [0, 12]", source)

    disturbance = _parse_disturbance(top, constraints, controller, source)

    top.reject_unknown()
    return Config(name, vehicle, constraints, controller, rti, ipopt, source, disturbance)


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
