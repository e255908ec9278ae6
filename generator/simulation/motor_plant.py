"""The motor-level plant (`--plant motors`): the rigid body of plant.py driven by four motors
through the Crazyflie firmware's power distribution, in the firmware's 1 kHz loop.

Per tick of TICK = 1 ms (the firmware's RATE_MAIN_LOOP), as the firmware's stabilizer does:
  1. a Drive gives the four uncapped motor commands (controllers/power_distribution.py): a torque
     controller's torque, held over its sample, through force-torque mode (TorqueDrive), or a
     controller that runs in the loop itself, such as the firmware's PID (controllers/pid.py),
     through legacy mode;
  2. the capping rule (power_distribution.cap) makes them 0..UINT16_MAX; a motor whose
     command is at 0 or at UINT16_MAX on a tick is saturated on that tick;
  3. each motor's command is a thrust c_i = command / UINT16_MAX * thrust_max, held over the
     tick. The motor's speed w_i (normalized, thrust_max at w = 1) follows the speed that
     gives it, sqrt(c_i / thrust_max), through a first-order lag of time constant
     MotorOptions.time_constant: w_i(s) = w_c + (w_i(0) - w_c) exp(-s / tau), exact over the
     tick. Its thrust is thrust_max w_i^2 clipped to [0, thrust_max], its drag torque about z
     +-thrust_to_torque times that;
  4. the rigid body (1)-(2) of plant.py is integrated over the tick by RK4 with the motors'
     torque (power_distribution.body_torque) plus PlantOptions.disturbance at each stage's
     own time, as plant.py does for its actuator lag.
The collective thrust holds the altitude: mass g / (cos phi cos theta) of the true attitude
at each tick (power_distribution.collective_thrust), the same for every controller; the
motors start at the hover thrust mass g / 4 each. The rotors' own inertia (the reaction
torque of a speed change) is not modelled.

A controller sample spans ticks_per_sample ticks (10 at 10 ms). advance() returns the torque
the motors delivered, averaged over the sample (RK4's weights), and keeps in last_sample the
ticks each motor spent saturated. PlantOptions.input_delay delays a torque controller's torque
by one sample, as for the body-torque plant; the body-torque plant's actuator_lag must be 0
here (the motors are the lag).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from attitude_nmpc.config import GRAVITY, X_LEVER, Config
from attitude_nmpc.controllers import power_distribution as pd
from attitude_nmpc.controllers.power_distribution import collective_thrust
from attitude_nmpc.simulation.plant import Plant, PlantError, PlantOptions, rigid_body_derivative

TICK = 1e-3  # s, the firmware's stabilizer loop (RATE_MAIN_LOOP = 1000 Hz)
# s: the motors' time constant when neither --motor-time-constant nor an [actuator] table
# gives one: the 70 ms of the Crazyflie comparison of issue 26 (the firmware states none).
DEFAULT_TIME_CONSTANT = 0.07
PLANTS = ("torque", "motors")  # --plant: the body-torque plant (plant.py), this one


@dataclass(frozen=True)
class MotorOptions:
    """How the motors respond; the rest of the vehicle is PlantOptions."""

    time_constant: float = DEFAULT_TIME_CONSTANT  # s, first-order speed lag (0: none)

    def __post_init__(self):
        if not (math.isfinite(self.time_constant) and self.time_constant >= 0):
            raise ValueError(f"the motor time constant must be a finite number >= 0 (s), got "
                             f"{self.time_constant!r}")


def configured_time_constant(config: Config) -> float:
    """s: the [actuator] table's time_constant when the configuration has one, else
    DEFAULT_TIME_CONSTANT. ValueError for per-axis values that differ: the four motors have
    one time constant."""
    actuator = getattr(config, "actuator", None)  # a table of a later version
    value = getattr(actuator, "time_constant", None)
    if value is None:
        return DEFAULT_TIME_CONSTANT
    values = {float(v) for v in np.atleast_1d(value)}
    if len(values) > 1:
        raise ValueError("the [actuator] table's time constants differ per axis; the motors "
                         "have one: give --motor-time-constant")
    return values.pop()


class Drive(Protocol):
    """What sets the motors at each tick of a sample."""

    def uncapped(self, plant: "MotorPlant") -> list[int]:
        """The four uncapped motor commands (firmware units) for the plant's current tick."""


class TorqueDrive:
    """A body torque held over the sample, mixed in force-torque mode with the collective
    thrust of the tick."""

    def __init__(self, torque):
        self.torque = tuple(float(v) for v in torque)

    def uncapped(self, plant: "MotorPlant") -> list[int]:
        m = plant.motors
        thrust = collective_thrust(plant.state[0], plant.state[1], m.mass)
        return pd.force_torque(thrust, self.torque, plant.lever, m.thrust_to_torque,
                               m.thrust_max)


class MotorPlant(Plant):
    """The vehicle with its motors. State [phi, theta, psi, omega_x, omega_y, omega_z] as
    Plant, plus the motors' normalized speeds (speeds, 4)."""

    def __init__(self, config: Config, options: PlantOptions = PlantOptions(),
                 motor_options: MotorOptions = MotorOptions()):
        if config.motors is None:
            raise ValueError(f"the motor-level plant needs a [motors] table, and "
                             f"{config.source or config.name} has none")
        if options.actuator_lag > 0:
            raise ValueError("the motor-level plant has no body-torque actuator lag (its "
                             "motors' time constant is the lag): actuator_lag must be 0")
        ticks = config.controller.sample_time / TICK
        if abs(ticks - round(ticks)) > 1e-9 * ticks or round(ticks) < 1:
            raise ValueError(f"the controller's sample time "
                             f"{config.controller.sample_time:g} s must be a whole number of "
                             f"the firmware's {TICK * 1e3:g} ms ticks")
        self.motors = config.motors
        self.motor_options = motor_options
        self.lever = X_LEVER * config.motors.arm_length
        self.ticks_per_sample = int(round(ticks))
        # RK4 steps per tick: PlantOptions.substeps per sample, at least one per tick
        self.tick_substeps = max(1, math.ceil(options.substeps / self.ticks_per_sample))
        super().__init__(config, options)

    def reset(self, state=None) -> None:
        super().reset(state)
        hover = self.motors.mass * GRAVITY / 4.0
        self.speeds = [math.sqrt(hover / self.motors.thrust_max)] * 4
        self.ticks = 0  # firmware ticks since reset (the stabilizer's step counter)
        self.last_sample = {"saturated_low": [0] * 4, "saturated_high": [0] * 4,
                            "capped": 0}
        # the in-loop sensors' noise: their own stream, so that measure()'s is the same as
        # on the body-torque plant for the same seed
        self._tick_rng = np.random.default_rng([self.options.seed, 1])

    @property
    def thrusts(self) -> list[float]:
        """N, each motor's thrust now."""
        return [self._thrust(w) for w in self.speeds]

    def _thrust(self, speed: float) -> float:
        return min(max(self.motors.thrust_max * speed * speed, 0.0), self.motors.thrust_max)

    def sense(self) -> tuple[np.ndarray, np.ndarray]:
        """What the firmware's estimator and gyro give a controller in the loop now: the Euler
        angles and the body rates with PlantOptions' noise (rad, rad/s)."""
        draw = self._tick_rng.standard_normal(6)
        return (self.state[:3] + self.options.angle_noise * draw[:3],
                self.state[3:] + self.options.gyro_noise * draw[3:])

    def advance(self, command) -> np.ndarray:
        """One controller sample. command: a torque (3, N m) that TorqueDrive mixes, or a
        Drive. Returns the torque the motors delivered, averaged over the sample (N m)."""
        if isinstance(command, (list, tuple, np.ndarray)):
            torque = np.array(command, dtype=float)
            if torque.shape != (3,) or not np.all(np.isfinite(torque)):
                raise ValueError(f"torque must be 3 finite numbers, got {command!r}")
            if self.options.input_delay:
                torque, self._pending_torque = self._pending_torque, torque
            drive = TorqueDrive(torque)
        else:
            drive = command
        low, high, capped = [0] * 4, [0] * 4, 0
        delivered = np.zeros(3)
        for _ in range(self.ticks_per_sample):
            commands, was_capped = pd.cap(drive.uncapped(self))
            capped += was_capped
            for i, c in enumerate(commands):
                low[i] += c <= 0
                high[i] += c >= pd.UINT16_MAX
            delivered += self._integrate_tick(commands)
            self.ticks += 1
        self.steps += 1
        if not np.all(np.isfinite(self.state)) or abs(self.state[1]) >= 0.5 * math.pi:
            raise PlantError(f"at t = {self.steps * self.sample_time:.6g} s the vehicle reached "
                             f"theta = {math.degrees(self.state[1]):.6g} deg: the Euler angles "
                             "(3) are singular at |theta| = 90 deg")
        self.last_sample = {"saturated_low": low, "saturated_high": high, "capped": capped}
        return delivered / self.ticks_per_sample

    def advance_tick(self, commands) -> np.ndarray:
        """One firmware tick with four capped motor commands (0 .. UINT16_MAX) held, for a loop
        that runs the firmware's tick itself (the Crazyflie app's closed-loop test, which
        mixes its adapter's output as the firmware does). Returns the tick's mean delivered
        torque (N m)."""
        commands = [float(c) for c in commands]
        if len(commands) != 4 or not all(0 <= c <= pd.UINT16_MAX for c in commands):
            raise ValueError(f"four motor commands in 0 .. {pd.UINT16_MAX}, got {commands!r}")
        torque = self._integrate_tick(commands)
        self.ticks += 1
        return torque

    def _integrate_tick(self, commands) -> np.ndarray:
        """Hold the commands for one tick; returns the tick's mean delivered torque."""
        m = self.motors
        tau = self.motor_options.time_constant
        commanded = [math.sqrt(c / pd.UINT16_MAX) for c in commands]  # normalized speeds
        start = list(self.speeds)
        d = self.options.disturbance

        def speeds_at(s):
            if tau == 0:
                return commanded
            decay = math.exp(-s / tau)
            return [wc + (w0 - wc) * decay for wc, w0 in zip(commanded, start)]

        def torque_at(s):
            forces = [self._thrust(w) for w in speeds_at(s)]
            t = pd.body_torque(forces, self.lever, m.thrust_to_torque)
            return (t[0] + d[0], t[1] + d[1], t[2] + d[2])

        h = TICK / self.tick_substeps
        x = self.state
        mean = np.zeros(3)
        for i in range(self.tick_substeps):
            s = i * h
            u0, um, u1 = torque_at(s), torque_at(s + 0.5 * h), torque_at(s + h)
            k1 = rigid_body_derivative(x, u0, self.inertia)
            k2 = rigid_body_derivative(x + 0.5 * h * k1, um, self.inertia)
            k3 = rigid_body_derivative(x + 0.5 * h * k2, um, self.inertia)
            k4 = rigid_body_derivative(x + h * k3, u1, self.inertia)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            mean += (np.array(u0) + 4.0 * np.array(um) + np.array(u1)) / 6.0 - d
        self.state = x
        self.speeds = list(speeds_at(TICK))
        return mean / self.tick_substeps
