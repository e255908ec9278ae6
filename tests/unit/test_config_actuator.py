"""The optional [actuator] table: time_constant, one number or three per-axis values (s)."""
from __future__ import annotations

import pytest

from attitude_nmpc.config import load_config

from helpers.paths import PAPER_TOML
from test_config import PAPER_TEXT, assert_names, config_error, load_text


def with_actuator(lines: str) -> str:
    return PAPER_TEXT + "\n[actuator]\n" + lines + "\n"


def test_without_the_table_there_is_no_actuator():
    assert load_config(PAPER_TOML).actuator is None


def test_one_number_is_every_axis(tmp_path):
    config = load_text(tmp_path, with_actuator("time_constant = 0.072"))
    assert config.actuator.time_constant == (0.072, 0.072, 0.072)


def test_three_values_per_axis(tmp_path):
    config = load_text(tmp_path, with_actuator("time_constant = [0.05, 0.06, 0.07]"))
    assert config.actuator.time_constant == (0.05, 0.06, 0.07)


@pytest.mark.parametrize("value, key, shown, reason", [
    ("0", "actuator.time_constant", "0.0", "must be > 0"),
    ("-0.01", "actuator.time_constant", "-0.01", "must be > 0"),
    ("[0.05, 0.0, 0.07]", "actuator.time_constant[1]", "0.0", "must be > 0"),
    ("[0.05, 0.06]", "actuator.time_constant", "[0.05, 0.06]", "expected 3 numbers, got 2"),
    ('"fast"', "actuator.time_constant", "'fast'", "expected a number"),
    ("nan", "actuator.time_constant", "nan", "expected a finite number"),
    ("20.0", "actuator.time_constant", "20.0", "must be <= 10 s"),
])
def test_bad_time_constants(tmp_path, value, key, shown, reason):
    error = config_error(tmp_path, with_actuator(f"time_constant = {value}"))
    assert_names(error, key, shown, reason)


def test_missing_and_unknown_keys(tmp_path):
    assert_names(config_error(tmp_path, with_actuator("")), "actuator.time_constant",
                 "(missing)", "required key is missing")
    error = config_error(tmp_path, with_actuator("time_constant = 0.05\ndelay = 1"))
    assert_names(error, "actuator.delay", "1", "unknown key")


def test_with_a_disturbance_table(tmp_path):
    text = (with_actuator("time_constant = 0.05")
            + "\n[disturbance]\ntorque_max = [1e-4, 1e-4, 1e-4]\n")
    config = load_text(tmp_path, text)
    assert config.actuator.time_constant == (0.05, 0.05, 0.05)
    assert config.disturbance.torque_max == (1e-4, 1e-4, 1e-4)
