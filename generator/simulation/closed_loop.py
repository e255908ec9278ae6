"""The closed loop: a controller (Controller protocol) drives the simulated vehicle (plant.py)
through a scenario's set points, one sample at a time.

Step k, at t = k delta: the plant is measured (x = [eta, eta_dot], docs/method.md §6 item 11),
the controller returns a torque for eta_d(k), the plant holds the applied torque until t +
delta. The Trajectory keeps, per step, the true state at t, the torque applied from t, and what the
controller reported.

With MotorOptions (`--plant motors`) the vehicle is the motor-level plant (motor_plant.py): a
sample is the firmware's ticks (1 ms each), the torque a controller returns is mixed at every
tick, and a controller that runs inside that loop (the firmware's PID) returns a Drive instead
(StepResult.drive), which the plant calls at each tick. The applied torque is then what the
motors delivered, averaged over the sample, and Trajectory.motors keeps each motor's thrust
and its saturated ticks.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from attitude_nmpc.config import Config
from attitude_nmpc.controllers.base import Controller, InputRefused, StepResult
from attitude_nmpc.simulation.motor_plant import MotorOptions, MotorPlant
from attitude_nmpc.simulation.plant import Plant, PlantError, PlantOptions, euler_rates
from attitude_nmpc.simulation.scenarios import Scenario


@dataclass
class Trajectory:
    """One closed-loop run: row k of every array belongs to step k (time t[k])."""

    controller: str  # the controller's name
    config_name: str
    scenario: str
    sample_time: float  # s
    plant_options: PlantOptions
    t: np.ndarray  # s, (N,)
    eta: np.ndarray  # true Euler angles at t, rad (N, 3)
    eta_dot: np.ndarray  # true Euler-angle rates W^-1(eta) omega at t, rad/s (N, 3)
    omega: np.ndarray  # true body rates at t, rad/s (N, 3)
    u: np.ndarray  # torque applied to the plant from t to t + delta, N m (N, 3)
    u_command: np.ndarray  # torque the controller returned at t (differs with input delay)
    eta_d: np.ndarray  # set point at t, rad (N, 3)
    x_measured: np.ndarray  # what the controller received, [eta, eta_dot] (N, 6)
    eps: np.ndarray  # terminal radius (33) the controller used (N,)
    status: np.ndarray  # controller status code (N,), see statuses.py
    solve_us: np.ndarray  # controller-reported solve time, microseconds (N,)
    solves: np.ndarray  # per step, StepResult.solves: QPs (RTI) or NLPs (Ipopt) (N,)
    final_state: np.ndarray  # true [eta, omega] at t = N delta, after the last step (6,)
    details: dict[str, np.ndarray] = field(default_factory=dict)
    # StepResult.details, one array per key with a row per step: float with NaN where a step
    # did not report the key, or an object array (None where missing) for non-numbers.
    motor_options: MotorOptions | None = None  # None: the body-torque plant
    # the motor-level plant's rows: "thrust" (N, 4) each motor's thrust at t (N);
    # "saturated_low", "saturated_high" (N, 4) the ticks of the sample from t at which its
    # command was at 0 / at full thrust; "ticks" the ticks per sample
    motors: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        return len(self.t)


class ClosedLoopError(RuntimeError):
    """The run could not go on. `trajectory` holds the steps completed before the failure."""

    def __init__(self, message: str, trajectory: Trajectory):
        super().__init__(message)
        self.trajectory = trajectory


def _stack_details(values: list) -> np.ndarray:
    """One array for a details key: rows of equal-shaped numbers, NaN where missing."""
    present = [v for v in values if v is not None]
    try:
        arrays = [np.asarray(v, dtype=float) for v in present]
    except (TypeError, ValueError):
        arrays = None
    if arrays and all(a.shape == arrays[0].shape for a in arrays):
        stacked = np.full((len(values), *arrays[0].shape), np.nan)
        rows = [i for i, v in enumerate(values) if v is not None]
        stacked[rows] = arrays
        return stacked
    stacked = np.empty(len(values), dtype=object)
    for i, v in enumerate(values):
        stacked[i] = v
    return stacked


class _Recorder:
    def __init__(self, steps: int):
        self.steps = steps
        self.rows: dict[str, np.ndarray] = {
            "eta": np.zeros((steps, 3)), "eta_dot": np.zeros((steps, 3)),
            "omega": np.zeros((steps, 3)), "u": np.zeros((steps, 3)),
            "u_command": np.zeros((steps, 3)), "eta_d": np.zeros((steps, 3)),
            "x_measured": np.zeros((steps, 6)), "eps": np.zeros(steps),
            "status": np.zeros(steps, dtype=int), "solve_us": np.zeros(steps),
            "solves": np.zeros(steps, dtype=int)}
        self.details: dict[str, list] = {}
        self.motors: dict[str, np.ndarray] = {}
        self.done = 0

    def record_motors(self, k, thrusts, sample: dict, ticks: int):
        if not self.motors:
            self.motors = {key: np.zeros((self.steps, 4), dtype=dtype) for key, dtype in (
                ("thrust", float), ("saturated_low", int), ("saturated_high", int))}
            self.motors["ticks"] = np.array(ticks)
        self.motors["thrust"][k] = thrusts
        self.motors["saturated_low"][k] = sample["saturated_low"]
        self.motors["saturated_high"][k] = sample["saturated_high"]

    def record(self, k, plant_state, x_measured, eta_d, result: StepResult, u_applied):
        r = self.rows
        r["eta"][k] = plant_state[:3]
        r["omega"][k] = plant_state[3:]
        r["eta_dot"][k] = euler_rates(plant_state[0], plant_state[1], plant_state[3:])
        r["x_measured"][k] = x_measured
        r["eta_d"][k] = eta_d
        r["u_command"][k] = result.u
        r["u"][k] = u_applied
        r["eps"][k] = result.eps
        r["status"][k] = result.status
        r["solve_us"][k] = result.solve_us
        r["solves"][k] = result.solves
        for key, value in result.details.items():
            self.details.setdefault(key, [None] * self.steps)[k] = value
        self.done = k + 1

    def trajectory(self, config, controller, scenario, options, final_state,
                   motor_options=None) -> Trajectory:
        n = self.done
        dt = config.controller.sample_time
        return Trajectory(
            controller=controller.name, config_name=config.name, scenario=scenario.name,
            sample_time=dt, plant_options=options, t=dt * np.arange(n),
            final_state=np.array(final_state, dtype=float),
            details={key: _stack_details(values[:n]) for key, values in self.details.items()},
            motor_options=motor_options,
            motors={key: (value if key == "ticks" else value[:n].copy())
                    for key, value in self.motors.items()},
            **{key: array[:n].copy() for key, array in self.rows.items()})


class BadStepResult(ValueError):
    """A controller returned something the plant cannot apply."""


def _checked(result: StepResult, controller: Controller) -> StepResult:
    u = np.asarray(result.u, dtype=float)
    problem = None
    if u.shape != (3,):
        problem = f"a torque of shape {u.shape} instead of 3 values"
    elif not np.all(np.isfinite(u)):
        problem = f"a non-finite torque {u!r}"
    elif not (np.isfinite(result.eps) and np.isfinite(result.solve_us)):
        problem = f"eps = {result.eps!r}, solve_us = {result.solve_us!r} (not finite)"
    if problem:
        raise BadStepResult(f"controller {controller.name!r} returned {problem}")
    result.u = u
    return result


def run_closed_loop(config: Config, controller: Controller, scenario: Scenario,
                    steps: int | None = None, plant_options: PlantOptions = PlantOptions(),
                    progress: bool | None = None,
                    motors: MotorOptions | None = None) -> Trajectory:
    """Run `steps` samples (default: the scenario's length) from the level rest state.

    motors: run the motor-level plant with these motors (None: the body-torque plant).

    progress: show a tqdm bar on stderr; None shows it only when stderr is a terminal.
    Raises ClosedLoopError (with the completed steps) if the controller or the plant fails.
    """
    if scenario.sample_time != config.controller.sample_time:
        raise ValueError(f"scenario {scenario.name!r} is sampled every {scenario.sample_time} s,"
                         f" the controller every {config.controller.sample_time} s")
    steps = scenario.length if steps is None else steps
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    show = sys.stderr.isatty() if progress is None else progress
    if motors is None and getattr(controller, "drives_motors", False):
        raise ValueError(f"controller {controller.name!r} drives the motors in the firmware's "
                         "loop: it needs the motor-level plant (--plant motors)")
    plant = Plant(config, plant_options) if motors is None else MotorPlant(
        config, plant_options, motors)
    controller.reset()
    recorder = _Recorder(steps)
    bar = tqdm(total=steps, disable=not show, unit="step", file=sys.stderr,
               desc=f"{controller.name} on {scenario.name}")
    try:
        for k in range(steps):
            state = plant.state.copy()
            x_measured = plant.measure()
            eta_d = scenario.eta_d(k)
            thrusts = plant.thrusts if motors is not None else None
            try:
                result = _checked(controller.step(x_measured, eta_d), controller)
                u_applied = plant.advance(result.u if result.drive is None else result.drive)
            except (BadStepResult, InputRefused, PlantError) as exc:
                partial = recorder.trajectory(config, controller, scenario, plant_options,
                                              plant.state, motors)
                raise ClosedLoopError(f"step {k} (t = {k * plant.sample_time:.6g} s): {exc}",
                                      partial) from exc
            if result.drive is not None:
                result.u = np.asarray(result.drive.commanded_torque(), dtype=float)
            recorder.record(k, state, x_measured, eta_d, result, u_applied)
            if motors is not None:
                recorder.record_motors(k, thrusts, plant.last_sample, plant.ticks_per_sample)
            bar.update()
    finally:
        bar.close()
    return recorder.trajectory(config, controller, scenario, plant_options, plant.state,
                               motors)
