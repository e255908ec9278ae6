"""The firmware's PID (controllers/pid.py): the figure of the firmware's own test
(test_python/test_controller_pid.py at 2a18fc2: the level rest state gives zero outputs),
single updates computed by hand from pid.c, the 500 Hz schedule, the limits, the signs on the
motor-level plant, and a closed-loop step."""
from __future__ import annotations

import math

import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.pid import (ATTITUDE_GAINS, CascadedPid, Pid, PidController,
                                           saturate_int16)
from attitude_nmpc.controllers.registry import ControllerUnavailable
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.motor_plant import MotorOptions
from attitude_nmpc.simulation.scenarios import Scenario

from helpers.paths import CRAZYFLIE_TOML, PAPER_TOML

CONFIG = load_config(CRAZYFLIE_TOML)
LEVEL = (0.0, 0.0, 0.0)


def test_the_firmware_test_level_rest_gives_zero_outputs():
    pid = CascadedPid()
    assert pid.tick(100, LEVEL, LEVEL, LEVEL) == (0, 0, 0)


def test_one_update_by_hand():
    """1 deg of roll error at rest, the first 500 Hz update (dt = 2 ms): rate set point
    kp e + ki e dt = 6 + 3 * 0.002 = 6.006 deg/s; rate output 250 * 6.006 + 500 * 6.006 *
    0.002 + 2.5 * 0 = 1507.506 -> 1507 (truncated)."""
    pid = CascadedPid()
    assert pid.tick(0, LEVEL, LEVEL, (1.0, 0.0, 0.0)) == (1507, 0, 0)


def test_the_derivative_acts_on_the_measurement():
    """The rate PID's D: 2.5 (previous - measured) / dt; a set-point step gives no kick."""
    rate = Pid(ATTITUDE_GAINS[0].__class__(250.0, 500.0, 2.5, 33.3))
    rate.desired = 0.0
    rate.update(0.0)
    # measured 10 deg/s: P -2500, D 2.5 * (-10) / 0.002 = -12500, I 500 * (-10 * 0.002) = -10
    assert rate.update(10.0) == pytest.approx(-2500 - 12500 - 10, rel=1e-12)
    rate.desired = 50.0  # a step of the set point: P and I only
    assert rate.update(10.0) == pytest.approx(250 * 40 + 500 * (-0.02 + 0.08), rel=1e-12)


def test_the_loops_run_at_500_hz():
    pid = CascadedPid()
    first = pid.tick(0, LEVEL, LEVEL, (2.0, 0.0, 0.0))
    assert pid.tick(1, (1.0, 0, 0), LEVEL, (2.0, 0.0, 0.0)) == first  # odd tick: held
    assert pid.tick(2, (1.0, 0, 0), LEVEL, (2.0, 0.0, 0.0)) != first


def test_the_integral_limits():
    """A held 10 deg error: the attitude integral stops at 20 (deg s), so the rate set point
    tends to 6 * 10 + 3 * 20 = 120 deg/s."""
    pid = Pid(ATTITUDE_GAINS[0])
    pid.desired = 10.0
    for _ in range(2000):  # 4 s
        output = pid.update(0.0)
    assert pid.integral == 20.0
    assert output == pytest.approx(120.0, rel=1e-12)


def test_the_yaw_error_is_wrapped():
    """Yaw set point 170 deg, measured -170 deg: the error is -20 deg, the short way."""
    pid = CascadedPid()
    roll, pitch, yaw = pid.tick(0, (0, 0, -170.0), LEVEL, (0, 0, 170.0))
    # yaw rate set point 6 * (-20) + 1 * (-20 * 0.002) = -120.04 deg/s; yaw rate output
    # 120 * (-120.04) + 16.7 * (-0.24008) = -14408.8 -> -14408, negated: +14408
    assert (roll, pitch, yaw) == (0, 0, 14408)


def test_the_outputs_saturate_as_int16():
    assert saturate_int16(40000.7) == 32767
    assert saturate_int16(-40000.7) == -32767
    assert saturate_int16(-12.9) == -12


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_a_set_point_gives_a_torque_towards_it(axis):
    """On the motor-level plant, the PID's commanded torque pushes each axis towards its set
    point (the legacy pitch sign and the yaw negation undone)."""
    controller = PidController(CONFIG)
    eta_d = np.zeros(3)
    eta_d[axis] = 0.1
    scenario = Scenario("one", 0.01, np.array([0.0]), eta_d[None, :], 2)
    tr = run_closed_loop(CONFIG, controller, scenario, motors=MotorOptions(0.03),
                         progress=False)
    assert tr.u_command[0, axis] > 0
    assert np.all(np.abs(np.delete(tr.u_command[0], axis)) < 1e-3 * tr.u_command[0, axis])
    assert tr.u[1, axis] > 0  # the motors deliver it (lagged)


def test_a_roll_step_settles_without_offset():
    """10 deg of roll on the Crazyflie's motors (70 ms): 0.58 deg of overshoot (measured), then
    the attitude integrator, wound up during the step, returns it at ki / kp = 0.5 /s (0.37
    deg after 2 s, 0.014 deg after 8 s, measured): below 0.05 deg after 8 s is the
    integrator's doing (a P loop would keep its offset). Pitch and yaw stay level: at theta =
    psi = 0 a roll couples into neither."""
    controller = PidController(CONFIG)
    scenario = Scenario("roll step", 0.01, np.array([0.0]),
                        np.array([[math.radians(10.0), 0.0, 0.0]]), 800)
    tr = run_closed_loop(CONFIG, controller, scenario, motors=MotorOptions(0.07),
                         progress=False)
    error = np.degrees(tr.eta[-1] - tr.eta_d[-1])
    assert abs(error[0]) < 0.05
    assert np.degrees(tr.eta[400, 0]) - 10.0 > 0.05  # still returning after 4 s
    assert np.all(np.abs(np.degrees(tr.eta[:, 1:])) < 1e-9)
    assert np.max(np.degrees(tr.eta[:, 0])) < 11.0


def test_it_needs_the_motors():
    with pytest.raises(ControllerUnavailable, match=r"\[motors\] table"):
        PidController(load_config(PAPER_TOML))
    with pytest.raises(ValueError, match="motor-level plant"):
        run_closed_loop(CONFIG, PidController(CONFIG),
                        Scenario("one", 0.01, np.array([0.0]), np.zeros((1, 3)), 1),
                        progress=False)
