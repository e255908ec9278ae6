"""The "pid" baseline: the Crazyflie firmware's cascaded attitude and rate PID, reimplemented
from bitcraze/crazyflie-firmware at 2a18fc2 (src/utils/src/pid.c,
src/modules/src/controller/attitude_pid_controller.c and controller_pid.c, with the defaults of
src/platform/interface/platform_defaults_cf2.h and platform_defaults.h), in the firmware's
own units, for the motor-level plant (simulation/motor_plant.py), which calls PidDrive at each tick.

What it does at each tick of the firmware's 1 kHz loop (stabilizerStep = tick):
  * on even ticks (ATTITUDE_RATE = 500 Hz, RATE_DO_EXECUTE), the attitude PIDs turn the
    angle errors into rate set points (deg/s) and the rate PIDs the rate errors into the
    legacy outputs roll, pitch, yaw (int16, saturated to +-INT16_MAX), yaw negated; on odd
    ticks the outputs are held;
  * every tick, the legacy power distribution (power_distribution.legacy) of those outputs
    and of the collective thrust, thrust / 4 / thrust_max * UINT16_MAX per motor (the thrust
    that holds the altitude, power_distribution.collective_thrust: the firmware's manual mode, in
    which controller_pid.c takes setpoint->thrust as it is).
Conventions: state_t's legacy pitch is -theta (deg), the attitude set points likewise
(roll = phi_d, pitch = -theta_d, yaw = psi_d wrapped to +-180 deg, as modeAbs caps it), and
the rate loop measures (gyro.x, -gyro.y, gyro.z) in deg/s, as controller_pid.c does. The
measured yaw is the estimator's, within +-180 deg, and the yaw errors are wrapped once, as
pidUpdate does: the firmware turns the short way to a yaw set point.

The firmware's defaults: its low-pass filters (ATTITUDE_LPF_ENABLE, ATTITUDE_RATE_LPF_ENABLE)
and CONFIG_CONTROLLER_PID_FILTER_ALL are off, so no filter is modelled; the output limits are
DEFAULT_PID_OUTPUT_LIMIT = 0 (none) and the feed-forward gains 0. The firmware computes in
float32, this in double. The first tick reinitializes the PIDs at the measured attitude, as
controllerPidReinitialize does when the set point's mode changes (here: at arming).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from attitude_nmpc import statuses
from attitude_nmpc.config import Config
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers import power_distribution as pd
from attitude_nmpc.controllers.power_distribution import collective_thrust

FIRMWARE_COMMIT = "2a18fc29"  # bitcraze/crazyflie-firmware
ATTITUDE_PERIOD_TICKS = 2  # RATE_MAIN_LOOP / ATTITUDE_RATE = 1000 / 500
ATTITUDE_DT = 1.0 / 500.0  # s, ATTITUDE_UPDATE_DT: the dt of every PID
# The PID certifies nothing: its steps count as uncertified.
STATUS = statuses.FALLBACK_UNCERTIFIED


@dataclass(frozen=True)
class Gains:
    """One PID's gains and integral limit (platform_defaults_cf2.h)."""

    kp: float
    ki: float
    kd: float
    integral_limit: float  # iLimit: |integ| <= it (0: none)
    kff: float = 0.0
    output_limit: float = 0.0  # DEFAULT_PID_OUTPUT_LIMIT: 0, none


# PID_<AXIS>_KP, _KI, _KD, _INTEGRATION_LIMIT: attitude loop (deg -> deg/s), rate loop
# (deg/s -> legacy units).
ATTITUDE_GAINS = (Gains(6.0, 3.0, 0.0, 20.0), Gains(6.0, 3.0, 0.0, 20.0),
                  Gains(6.0, 1.0, 0.35, 360.0))
RATE_GAINS = (Gains(250.0, 500.0, 2.5, 33.3), Gains(250.0, 500.0, 2.5, 33.3),
              Gains(120.0, 16.7, 0.0, 166.7))


def wrap_degrees(angle: float) -> float:
    """capAngle: within [-180, 180] deg."""
    while angle > 180.0:
        angle -= 360.0
    while angle < -180.0:
        angle += 360.0
    return angle


def _wrap_once(value: float) -> float:
    """pidUpdate's yaw correction: one turn at most."""
    if value > 180.0:
        return value - 360.0
    if value < -180.0:
        return value + 360.0
    return value


class Pid:
    """pid.c's PidObject and pidUpdate, without the optional filter (off by default)."""

    def __init__(self, gains: Gains, dt: float = ATTITUDE_DT):
        self.gains, self.dt = gains, dt
        self.desired = 0.0
        self.reset(0.0)

    def reset(self, measured: float) -> None:
        """pidReset: the error, integral and derivative cleared, the last measurement set."""
        self.previous = measured
        self.integral = 0.0

    def update(self, measured: float, is_yaw: bool = False) -> float:
        g = self.gains
        error = self.desired - measured
        # D on the measurement, not on the error: no kick at a set-point step
        delta = self.previous - measured
        if is_yaw:
            error, delta = _wrap_once(error), _wrap_once(delta)
        output = g.kp * error + g.kd * delta / self.dt
        self.integral += error * self.dt
        if g.integral_limit != 0:
            self.integral = min(max(self.integral, -g.integral_limit), g.integral_limit)
        output += g.ki * self.integral + g.kff * self.desired
        if g.output_limit != 0:
            output = min(max(output, -g.output_limit), g.output_limit)
        self.previous = measured
        return output


def saturate_int16(value: float) -> int:
    """saturateSignedInt16: +-INT16_MAX, else truncated toward zero."""
    if value > pd.INT16_MAX:
        return pd.INT16_MAX
    if value < -pd.INT16_MAX:
        return -pd.INT16_MAX
    return int(math.trunc(value))


class CascadedPid:
    """attitude_pid_controller.c with controller_pid.c's tick logic for an absolute attitude
    set point and a given thrust (legacy units). Angles in degrees, pitch in the legacy sign."""

    def __init__(self):
        self.attitude = [Pid(g) for g in ATTITUDE_GAINS]
        self.rate = [Pid(g) for g in RATE_GAINS]
        self.output = (0, 0, 0)  # control->roll, pitch, yaw (yaw already negated)
        self.started = False

    def reinitialize(self, attitude) -> None:
        """attitudeControllerResetAllPID: the angle PIDs at the measured attitude, the rate
        PIDs at zero."""
        for pid, measured in zip(self.attitude, attitude):
            pid.reset(measured)
        for pid in self.rate:
            pid.reset(0.0)

    def tick(self, tick: int, attitude, gyro, attitude_desired) -> tuple[int, int, int]:
        """The legacy outputs after controllerPid at stabilizerStep `tick`. attitude: roll,
        legacy pitch, yaw (deg); gyro: x, y, z (deg/s, as the sensors give them);
        attitude_desired: roll, legacy pitch, yaw (deg)."""
        if not self.started:
            self.reinitialize(attitude)
            self.started = True
        if tick % ATTITUDE_PERIOD_TICKS == 0:
            rates = []
            for axis, (pid, measured, desired) in enumerate(
                    zip(self.attitude, attitude, attitude_desired)):
                pid.desired = wrap_degrees(desired) if axis == 2 else desired
                rates.append(pid.update(measured, is_yaw=axis == 2))
            measured_rates = (gyro[0], -gyro[1], gyro[2])
            outputs = []
            for pid, measured, desired in zip(self.rate, measured_rates, rates):
                pid.desired = desired
                outputs.append(saturate_int16(pid.update(measured)))
            self.output = (outputs[0], outputs[1], -outputs[2])
        return self.output


class PidDrive:
    """The PID and the legacy power distribution over one controller sample (a Drive of
    motor_plant.py), towards one set point."""

    def __init__(self, controller: "PidController", eta_d):
        self.controller = controller
        phi_d, theta_d, psi_d = (math.degrees(v) for v in eta_d)
        self.desired = (phi_d, -theta_d, wrap_degrees(psi_d))
        self.torque_sum = np.zeros(3)
        self.ticks = 0

    def uncapped(self, plant) -> list[int]:
        eta, omega = plant.sense()
        attitude = (math.degrees(eta[0]), -math.degrees(eta[1]),
                    wrap_degrees(math.degrees(eta[2])))
        gyro = tuple(math.degrees(w) for w in omega)
        roll, pitch, yaw = self.controller.pid.tick(plant.ticks, attitude, gyro, self.desired)
        m = plant.motors
        thrust = (collective_thrust(plant.state[0], plant.state[1], m.mass) / 4.0
                  / m.thrust_max * pd.UINT16_MAX)
        per_unit = self.controller.torque_per_unit
        self.torque_sum += (per_unit[0] * roll, per_unit[1] * pitch, -per_unit[2] * yaw)
        self.ticks += 1
        return pd.legacy(thrust, roll, pitch, yaw)

    def commanded_torque(self) -> np.ndarray:
        """N m: the torque the legacy outputs asked for, averaged over the sample's ticks
        (before the motors clip it)."""
        return self.torque_sum / max(self.ticks, 1)


class PidController:
    name = "pid"
    drives_motors = True  # runs inside the firmware's loop: the motor-level plant only

    def __init__(self, config: Config):
        from attitude_nmpc.controllers.registry import ControllerUnavailable
        if config.motors is None:
            raise ControllerUnavailable(
                f"controller 'pid' flies the motors in the firmware's units: "
                f"{config.source or config.name} needs a [motors] table")
        m = config.motors
        lever = m.arm_length / math.sqrt(2.0)
        self.torque_per_unit = pd.legacy_torque_per_unit(lever, m.thrust_to_torque,
                                                          m.thrust_max)
        self.reset()

    def reset(self) -> None:
        """The firmware's state at arming."""
        self.pid = CascadedPid()

    def step(self, x: np.ndarray, eta_d: np.ndarray) -> StepResult:
        start = time.perf_counter()
        drive = PidDrive(self, eta_d)
        solve_us = 1e6 * (time.perf_counter() - start)
        # u is replaced by drive.commanded_torque() once the sample has run (closed_loop.py);
        # no terminal set: eps 0
        return StepResult(u=np.zeros(3), status=STATUS, eps=0.0, solve_us=solve_us,
                          solves=0, drive=drive)


def make(config: Config) -> PidController:
    return PidController(config)
