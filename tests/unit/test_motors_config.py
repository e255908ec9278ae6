"""The [motors] table: the torque boxes derived from the motors (config.derive_torque_boxes),
and the errors of the table and of a torque_max beyond the motors."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from attitude_nmpc.config import ConfigError, derive_torque_boxes, load_config, round_down

from helpers.paths import CRAZYFLIE_TOML, EXAMPLES

CRAZYFLIE_TEXT = CRAZYFLIE_TOML.read_text(encoding="utf-8")


def load_text(tmp_path: Path, text: str):
    path = tmp_path / "config.toml"
    path.write_text(text, encoding="utf-8")
    return load_config(path)


def edited(old: str, new: str) -> str:
    assert old in CRAZYFLIE_TEXT, old
    return CRAZYFLIE_TEXT.replace(old, new, 1)


def config_error(tmp_path, text) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_text(tmp_path, text)
    return info.value


def test_the_crazyflie_boxes_come_from_its_motors():
    config = load_config(CRAZYFLIE_TOML)
    assert "torque_max" not in CRAZYFLIE_TEXT.split("[constraints]")[1].split("[")[0]
    # the figures the hand derivation gave, as the floats their TOML literals read as
    assert config.constraints.torque_max == (1.9e-3, 1.9e-3, 2.6e-4)
    assert config.motors.thrust_max == 0.12 and config.motors.mass == 0.029


def test_the_thrust_upgrade_boxes_come_from_its_motors():
    config = load_config(EXAMPLES / "crazyflie_thrust_upgrade.toml")
    assert config.constraints.torque_max == (3.1e-3, 3.1e-3, 3.2e-4)


def test_the_derivation_by_hand():
    """Each figure of the derivation, computed here from the firmware's constants."""
    m = load_config(CRAZYFLIE_TOML).motors
    d = derive_torque_boxes(m)
    a = 0.046 / math.sqrt(2)
    hover = 0.029 * 9.81 / 4  # 0.0711225 N
    usable = 0.8 * (0.12 - hover)  # the thrust to full power is the smaller headroom
    assert d.lever == pytest.approx(a, rel=1e-15)
    assert d.hover_thrust == pytest.approx(hover, rel=1e-15)
    assert d.usable == pytest.approx(usable, rel=1e-15)
    assert d.exact[0] == pytest.approx(4 * a * 0.3775 * usable, rel=1e-14)
    assert d.exact[2] == pytest.approx(4 * m.thrust_to_torque * 0.245 * usable, rel=1e-14)
    # all three axes at their bound at once need no more than the usable headroom
    assert sum(t / n for t, n in zip(d.exact, d.torque_per_newton)) <= usable * (1 + 1e-15)


@pytest.mark.parametrize("value, expected", [(1.9205e-3, 1.9e-3), (2.6797e-4, 2.6e-4),
                                             (2.6e-4, 2.6e-4), (3.1319e-3, 3.1e-3),
                                             (0.5, 0.5), (12.99, 12.0)])
def test_rounding_down_to_two_digits(value, expected):
    assert round_down(value) == expected


def test_a_given_torque_max_within_the_motors_is_kept(tmp_path):
    text = edited("rate_max = 3.5 ", "torque_max = [1.5e-3, 1.9e-3, 2.0e-4]\nrate_max = 3.5 ")
    assert load_text(tmp_path, text).constraints.torque_max == (1.5e-3, 1.9e-3, 2.0e-4)


def test_a_torque_max_beyond_the_motors_names_the_axis_and_both_figures(tmp_path):
    text = edited("rate_max = 3.5 ", "torque_max = [1.9e-3, 2.0e-3, 2.0e-4]\nrate_max = 3.5 ")
    error = config_error(tmp_path, text)
    message = str(error)
    assert error.key == "constraints.torque_max[1]"
    assert "pitch axis" in message
    assert "0.002 N m > 0.00192052 N m" in message  # given, and what the motors deliver
    assert "\n" not in message


def test_without_motors_torque_max_is_required(tmp_path):
    start = CRAZYFLIE_TEXT.index("\n[motors]\n")
    end = CRAZYFLIE_TEXT.index("\n[controller]\n")
    error = config_error(tmp_path, CRAZYFLIE_TEXT[:start] + CRAZYFLIE_TEXT[end:])
    assert error.key == "constraints.torque_max"
    assert "required key is missing" in str(error)


@pytest.mark.parametrize("old, new, key, reason", [
    ('layout = "x"', 'layout = "plus"', "motors.layout", "must be one of 'x'"),
    ("arm_length = 0.046", "arm_length = 0", "motors.arm_length", "must be > 0"),
    ("thrust_max = 0.12", "thrust_max = -0.12", "motors.thrust_max", "must be > 0"),
    ("mass = 0.029", "mass = 0.05", "motors.mass",
     "the hover thrust per motor, mass g / 4 = 0.122625 N, must be below motors.thrust_max"),
    ("collective_reserve = 0.2", "collective_reserve = 1.0", "motors.collective_reserve",
     "must be in [0, 1)"),
    ("collective_reserve = 0.2", "collective_reserve = 0.2\nspin = 1",
     "motors.spin", "unknown key"),
    ("collective_reserve = 0.2", "", "motors.collective_reserve", "required key is missing"),
])
def test_errors_of_the_table(tmp_path, old, new, key, reason):
    error = config_error(tmp_path, edited(old, new))
    assert error.key == key
    assert reason in str(error)
    assert "\n" not in str(error)
