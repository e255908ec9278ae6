"""The firmware's power distribution (controllers/power_distribution.py): the figures of the
firmware's own tests (test_python/test_power_distribution.py at 2a18fc2), and the mixer and
the capping against motor thrusts computed here by hand."""
from __future__ import annotations

import math

import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers import power_distribution as pd

from helpers.paths import CRAZYFLIE_TOML

MOTORS = load_config(CRAZYFLIE_TOML).motors
LEVER = 0.046 / math.sqrt(2)  # m
K = MOTORS.thrust_to_torque
T_MAX = 0.12  # N
NEWTON = T_MAX / 65535  # N per unit of a motor command


# -- the firmware's tests -------------------------------------------------------------------
def test_legacy_hover_roll_pitch_yaw():
    assert pd.legacy(10, 0, 0, 0) == [10, 10, 10, 10]
    assert pd.legacy(0, 10, 0, 0) == [-5, -5, 5, 5]
    assert pd.legacy(0, 0, 12, 0) == [6, -6, -6, 6]
    assert pd.legacy(0, 0, 0, 20) == [20, -20, 20, -20]


def test_force_torque_thrust_alone_gives_every_motor_a_command():
    assert all(c > 0 for c in pd.force_torque(0.1, (0, 0, 0), LEVER, K, T_MAX))


@pytest.mark.parametrize("uncapped, expected, capped", [
    ([1000, 2000, 3000, 4000], [1000, 2000, 3000, 4000], False),
    ([-1000, -2000, -3000, -4000], [0, 0, 0, 0], False),
    ([65536] * 4, [65535] * 4, True),
    ([65536, 65540, 65545, 65550], [65535 - 14, 65535 - 10, 65535 - 5, 65535], True),
    ([0, 5, 1000, 65545], [0, 0, 990, 65535], True),
])
def test_the_capping_rule(uncapped, expected, capped):
    assert pd.cap(uncapped) == (expected, capped)


# -- by hand --------------------------------------------------------------------------------
def test_force_torque_by_hand():
    """0.3 N collective, tau = (1e-3, -5e-4, 1e-4) N m on the Crazyflie: each motor's force
    T/4 -+ tau_x/(4a) -+ tau_y/(4a) -+ tau_z/(4k), in units of thrust_max / 65535."""
    roll, pitch, yaw = 1e-3 / (4 * LEVER), -5e-4 / (4 * LEVER), 1e-4 / (4 * K)
    # 0.075 N each; roll 0.0076859 N, pitch -0.0038430 N, yaw 0.0035751 N
    forces = [0.075 - roll - pitch - yaw, 0.075 - roll + pitch + yaw,
              0.075 + roll + pitch - yaw, 0.075 + roll - pitch + yaw]
    assert forces == pytest.approx([0.067582, 0.067046, 0.075268, 0.090104], abs=1e-6)
    commands = pd.force_torque(0.3, (1e-3, -5e-4, 1e-4), LEVER, K, T_MAX)
    assert commands == [int(f / T_MAX * 65535) for f in forces]
    assert commands == pd.cap(commands)[0]  # within range: the cap leaves them


def test_a_negative_force_is_clipped_to_zero_before_the_cap():
    """Roll torque 4e-3 N m at 0.2 N: M1 and M2 would need 0.05 - 0.03074 - ... < 0."""
    commands = pd.force_torque(0.2, (4e-3, 0, 0), LEVER, K, T_MAX)
    dt = 4e-3 / (4 * LEVER)  # 0.030744 N
    assert commands[0] == commands[1] == int((0.05 - dt) / T_MAX * 65535)  # 10517
    commands = pd.force_torque(0.1, (4e-3, 0, 0), LEVER, K, T_MAX)
    assert commands[:2] == [0, 0]  # 0.025 - 0.0307 N < 0
    assert commands[2:] == [int((0.025 + dt) / T_MAX * 65535)] * 2


def test_the_cap_keeps_the_torque_and_gives_up_thrust():
    """0.4 N and tau_x = 3e-3 N m: M3 and M4 need 0.1 + 0.02306 N > thrust_max; every motor is
    lowered by the excess, so the roll difference (the torque) is kept."""
    uncapped = pd.force_torque(0.4, (3e-3, 0, 0), LEVER, K, T_MAX)
    assert uncapped[2] == uncapped[3] == int((0.1 + 3e-3 / (4 * LEVER)) / T_MAX * 65535)
    capped, was_capped = pd.cap(uncapped)
    assert was_capped
    assert capped[2] == capped[3] == 65535
    assert capped[2] - capped[0] == uncapped[2] - uncapped[0]
    forces = [c * NEWTON for c in capped]
    # the torque to one command unit of each motor (truncation)
    assert pd.body_torque(forces, LEVER, K)[0] == pytest.approx(3e-3, abs=4 * LEVER * NEWTON)


def test_body_torque_inverts_force_torque():
    """Away from clipping, the motors give back the commanded torque, to the truncation of
    each command to a whole unit (at most one unit per motor: 4 units of lever or k)."""
    torque = (1.2e-3, -1.7e-3, 2.2e-4)
    forces = [c * NEWTON for c in pd.force_torque(0.28, torque, LEVER, K, T_MAX)]
    got = pd.body_torque(forces, LEVER, K)
    assert got == pytest.approx(torque, abs=4 * max(LEVER, K) * NEWTON)
    assert sum(forces) == pytest.approx(0.28, abs=4 * NEWTON)


def test_legacy_units_as_torques():
    """legacy_torque_per_unit is the body torque of one unit of roll, pitch and yaw (the yaw
    before controller_pid.c's negation, which legacy() receives)."""
    per_unit = pd.legacy_torque_per_unit(LEVER, K, T_MAX)
    base = 30000
    for axis, (roll, pitch, yaw) in enumerate(((2000, 0, 0), (0, 2000, 0), (0, 0, -1000))):
        forces = [c * NEWTON for c in pd.legacy(base, roll, pitch, yaw)]
        torque = pd.body_torque(forces, LEVER, K)
        output = (roll, pitch, -yaw)[axis]
        assert torque[axis] == pytest.approx(per_unit[axis] * output, rel=1e-12)
        assert [t for i, t in enumerate(torque) if i != axis] == pytest.approx([0, 0], abs=1e-18)
    assert per_unit[1] < 0  # a positive legacy pitch is nose up: -theta
