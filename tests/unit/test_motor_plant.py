"""The motor-level plant (simulation/motor_plant.py): hover, the motors' first-order speed,
the clipping and its saturation count, the body-torque plant recovered without motor lag."""
from __future__ import annotations

import math

import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers import power_distribution as pd
from attitude_nmpc.controllers.power_distribution import collective_thrust
from attitude_nmpc.simulation.motor_plant import (MotorOptions, MotorPlant, TorqueDrive,
                                                  configured_time_constant)
from attitude_nmpc.simulation.plant import Plant, PlantOptions

from helpers.crazyflie import without_lag
from helpers.paths import CRAZYFLIE_TOML, PAPER_TOML

CONFIG = load_config(CRAZYFLIE_TOML)
M = CONFIG.motors
HOVER = M.mass * 9.81 / 4  # N per motor
LEVER = M.arm_length / math.sqrt(2)
# One command unit per motor, the truncation of force-torque mode: as a torque.
UNIT_TORQUE = 4 * max(LEVER, M.thrust_to_torque) * M.thrust_max / pd.UINT16_MAX


class Constant:
    """A Drive that sends the same commands on every tick."""

    def __init__(self, commands):
        self.commands = list(commands)

    def uncapped(self, plant):
        return self.commands


def test_the_level_hover_stays_at_rest():
    plant = MotorPlant(CONFIG, motor_options=MotorOptions(0.07))
    assert plant.thrusts == pytest.approx([HOVER] * 4, rel=1e-15)
    for _ in range(20):
        plant.advance(np.zeros(3))
    # the four commands are equal (one truncation): no torque, only the speed settles on the
    # command's truncated thrust
    np.testing.assert_array_equal(plant.state, np.zeros(6))
    assert plant.thrusts == pytest.approx([HOVER] * 4, abs=M.thrust_max / pd.UINT16_MAX)


def test_the_motor_speed_is_a_first_order_lag():
    """Commands held for the 10 ticks of a sample: w = w_c + (w_0 - w_c) exp(-10 ms / tau)."""
    tau = 0.05
    plant = MotorPlant(CONFIG, motor_options=MotorOptions(tau))
    w0 = math.sqrt(HOVER / M.thrust_max)
    commands = [10000, 20000, 40000, 60000]
    plant.advance(Constant(commands))
    for w, c in zip(plant.speeds, commands):
        wc = math.sqrt(c / pd.UINT16_MAX)
        assert w == pytest.approx(wc + (w0 - wc) * math.exp(-0.01 / tau), rel=1e-14)
    assert plant.thrusts == pytest.approx([M.thrust_max * w * w for w in plant.speeds],
                                          rel=1e-15)


def test_capped_and_clipped_motors_count_as_saturated():
    """70000 is 4465 above full scale: the cap lowers all four by it (M1 at full thrust, M2
    and M3 at 0, M4 at 25535); the counts are per tick."""
    plant = MotorPlant(CONFIG, motor_options=MotorOptions(0.0))
    plant.advance(Constant([70000, 3000, -5, 30000]))
    assert plant.last_sample == {"saturated_low": [0, 10, 10, 0],
                                 "saturated_high": [10, 0, 0, 0], "capped": 10}
    assert plant.thrusts == pytest.approx([M.thrust_max, 0, 0,
                                           25535 / pd.UINT16_MAX * M.thrust_max], rel=1e-15)


def test_without_lag_the_motors_deliver_the_torque():
    """tau = 0 and a torque inside the box: one sample matches the body-torque plant to the
    commands' truncation, at most UNIT_TORQUE held for the sample."""
    u = np.array([1.5e-3, -1.2e-3, 2.0e-4])
    start = [0.1, -0.05, 0.3, 0.2, -0.1, 0.4]
    motors, body = MotorPlant(CONFIG, motor_options=MotorOptions(0.0)), Plant(CONFIG)
    motors.reset(start)
    body.reset(start)
    delivered = motors.advance(u)
    body.advance(u)
    assert delivered == pytest.approx(u, abs=UNIT_TORQUE)
    rate_bound = UNIT_TORQUE / min(CONFIG.vehicle.inertia) * 0.01  # rad/s over 10 ms
    np.testing.assert_allclose(motors.state[3:], body.state[3:], rtol=0, atol=rate_bound)
    np.testing.assert_allclose(motors.state[:3], body.state[:3], rtol=0,
                               atol=rate_bound * 0.01)


def test_the_lag_delays_the_torque():
    """With tau = 70 ms the first sample delivers the share 1 - tau/T (1 - exp(-T/tau)) of a
    small torque step, to first order in the torque (thrust ~ w^2 about the hover)."""
    tau, T = 0.07, 0.01
    plant = MotorPlant(CONFIG, motor_options=MotorOptions(tau))
    u = np.array([2e-4, 0, 0])
    delivered = plant.advance(u)
    share = 1 - tau / T * (1 - math.exp(-T / tau))  # the mean of 1 - exp(-s/tau) over T
    # second order in the relative thrust step dT/T_h = 2e-4 / (4 a) / 0.071 = 2 %: 1 %
    assert delivered[0] == pytest.approx(share * u[0], rel=0.01)


def test_the_collective_holds_the_weight():
    assert collective_thrust(0.0, 0.0, M.mass) == pytest.approx(4 * HOVER, rel=1e-15)
    tilted = collective_thrust(0.3, -0.2, M.mass)
    assert tilted * math.cos(0.3) * math.cos(-0.2) == pytest.approx(M.mass * 9.81, rel=1e-15)


def test_the_torque_drive_mixes_at_each_tick():
    plant = MotorPlant(CONFIG)
    plant.reset([0.2, 0.1, 0, 0, 0, 0])
    commands = TorqueDrive((0, 0, 0)).uncapped(plant)
    assert commands == [int(collective_thrust(0.2, 0.1, M.mass) / 4 / M.thrust_max
                            * pd.UINT16_MAX)] * 4


def test_the_input_delay_applies_the_previous_torque():
    plant = MotorPlant(CONFIG, PlantOptions(input_delay=True), MotorOptions(0.0))
    assert plant.advance([1e-3, 0, 0]) == pytest.approx([0, 0, 0], abs=1e-12)
    assert plant.advance([0, 0, 0])[0] == pytest.approx(1e-3, abs=UNIT_TORQUE)


def test_what_it_refuses():
    with pytest.raises(ValueError, match=r"needs a \[motors\] table"):
        MotorPlant(load_config(PAPER_TOML))
    with pytest.raises(ValueError, match="actuator_lag must be 0"):
        MotorPlant(CONFIG, PlantOptions(actuator_lag=0.01))
    with pytest.raises(ValueError, match="time constant"):
        MotorOptions(-0.01)


def test_the_time_constant_comes_from_an_actuator_table_when_there_is_one():
    class Actuator:
        time_constant = 0.033

    class WithActuator:
        actuator = Actuator()

    class WithoutActuator:
        pass

    assert configured_time_constant(WithActuator()) == 0.033
    assert configured_time_constant(WithoutActuator()) == 0.07  # the documented default
    # A parsed configuration holds three per-axis values (crazyflie.toml: one, 72 ms).
    assert configured_time_constant(CONFIG) == 0.072

    class PerAxis:
        time_constant = (0.03, 0.03, 0.05)

    class WithPerAxis:
        actuator = PerAxis()

    with pytest.raises(ValueError, match="--motor-time-constant"):
        configured_time_constant(WithPerAxis())


def test_without_lag_the_closed_loop_is_that_of_the_body_torque_plant():
    """The ctc law on paper for 3 s, both plants: the only difference is the truncation of
    each motor command to a whole unit (at most UNIT_TORQUE = 2.4e-7 N m per axis), measured
    at most 3e-5 rad on the angles and 1.1e-4 rad/s on the rates; bounds 3 times that. A motor
    lag of 20 ms moves them by more than 1e-3 rad. (crazyflie.toml without its [actuator]
    table: the rigid body's ctc law, the same on both plants.)"""
    from attitude_nmpc.controllers.registry import make_controller
    from attitude_nmpc.simulation.closed_loop import run_closed_loop
    from attitude_nmpc.simulation.scenarios import by_name
    config = without_lag()
    controller = make_controller("ctc", config)
    scenario = by_name("paper", config, None)
    body = run_closed_loop(config, controller, scenario, 300, progress=False)
    motors = run_closed_loop(config, controller, scenario, 300, progress=False,
                             motors=MotorOptions(0.0))
    assert np.max(np.abs(motors.eta - body.eta)) < 1e-4
    assert np.max(np.abs(motors.omega - body.omega)) < 3.3e-4
    assert motors.motors["thrust"].shape == (300, 4)
    lagged = run_closed_loop(config, controller, scenario, 300, progress=False,
                             motors=MotorOptions(0.02))
    assert np.max(np.abs(lagged.eta - body.eta)) > 1e-3
