"""Configuration errors: each class names the key, the value and the reason, in one line."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from attitude_nmpc.config import ConfigError, load_config

from helpers.paths import PAPER_TOML

# paper.toml without its [rti] table (the last one): [controller] last, the [rti] defaults
PAPER_TEXT = PAPER_TOML.read_text(encoding="utf-8").split("\n[rti]\n")[0] + "\n"


def with_rti(lines: str) -> str:
    """That text with an [rti] table of these lines."""
    return PAPER_TEXT + "\n[rti]\n" + lines


def edited(old: str, new: str) -> str:
    """The paper's configuration with one line replaced (the line must exist)."""
    assert old in PAPER_TEXT, old
    return PAPER_TEXT.replace(old, new, 1)


def load_text(tmp_path: Path, text: str):
    path = tmp_path / "config.toml"
    path.write_text(text, encoding="utf-8")
    return load_config(path)


def config_error(tmp_path: Path, text: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_text(tmp_path, text)
    return info.value


def assert_names(error: ConfigError, key: str, shown_value: str, reason: str):
    """The message names the key, the value (as shown) and the reason, on one line."""
    message = str(error)
    assert error.key == key
    assert f"{key} = {shown_value}: " in message
    assert reason in message
    assert "\n" not in message


def test_paper_config_loads():
    config = load_config(PAPER_TOML)
    assert config.name == "paper_quad"
    assert config.vehicle.inertia == (1.4e-5, 1.4e-5, 2.2e-5)
    assert config.constraints.torque_max == (43e-4, 43e-4, 17e-4)
    assert config.controller.horizon_steps == 5
    assert config.controller.terminal_weight == "discrete"  # the certified default


def test_missing_key(tmp_path):
    text = edited("inertia = [1.4e-5, 1.4e-5, 2.2e-5]", "")
    assert_names(config_error(tmp_path, text), "vehicle.inertia", "(missing)",
                 "required key is missing")


def test_missing_table(tmp_path):
    text = PAPER_TEXT[:PAPER_TEXT.index("[controller]")]
    assert_names(config_error(tmp_path, text), "controller", "(missing)",
                 "required key is missing")


def test_unknown_top_level_key(tmp_path):
    # A typo in the name of an optional table must not be silently ignored.
    text = PAPER_TEXT + "\n[ipot]\ntol = 1e-6\n"
    assert_names(config_error(tmp_path, text), "ipot", "{'tol': 1e-06}", "unknown key")


def test_unknown_key_in_a_table(tmp_path):
    text = PAPER_TEXT + 'terminal_wieght = "continuous"\n'  # appended to [controller]
    assert_names(config_error(tmp_path, text), "controller.terminal_wieght", "'continuous'",
                 "unknown key")


def test_wrong_type_string_for_number(tmp_path):
    text = edited("rate_max = 2.0", 'rate_max = "2.0"')
    assert_names(config_error(tmp_path, text), "constraints.rate_max", "'2.0'",
                 "expected a number")


def test_wrong_type_bool_for_number(tmp_path):
    text = edited("angle_max_deg = 5.0", "angle_max_deg = true")
    assert_names(config_error(tmp_path, text), "constraints.angle_max_deg", "True",
                 "expected a number")


def test_wrong_type_float_for_integer(tmp_path):
    text = edited("horizon_steps = 5", "horizon_steps = 5.5")
    assert_names(config_error(tmp_path, text), "controller.horizon_steps", "5.5",
                 "expected an integer")


def test_wrong_type_number_for_list(tmp_path):
    text = edited("R = [0.01, 0.01, 0.01]", "R = 0.01")
    assert_names(config_error(tmp_path, text), "controller.R", "0.01",
                 "expected a list of 3 numbers")


def test_wrong_type_in_a_list(tmp_path):
    text = edited("K_rate = [-0.8, -0.8, -0.8]", 'K_rate = [-0.8, "fast", -0.8]')
    assert_names(config_error(tmp_path, text), "controller.K_rate[1]", "'fast'",
                 "expected a number")


def test_wrong_length(tmp_path):
    text = edited("Q = [1, 1, 1, 0.1, 0.1, 0.1]", "Q = [1, 1, 1, 0.1, 0.1]")
    assert_names(config_error(tmp_path, text), "controller.Q", "[1, 1, 1, 0.1, 0.1]",
                 "expected 6 numbers, got 5")


@pytest.mark.parametrize("old, new, key, shown, reason", [
    ("angle_max_deg = 5.0", "angle_max_deg = 90.0", "constraints.angle_max_deg", "90.0",
     "must be in (0, 90)"),
    ("inertia = [1.4e-5, 1.4e-5, 2.2e-5]", "inertia = [1.4e-5, -1.4e-5, 2.2e-5]",
     "vehicle.inertia[1]", "-1.4e-05", "must be > 0"),
    ("torque_max = [43e-4, 43e-4, 17e-4]", "torque_max = [43e-4, 43e-4, 0.0]",
     "constraints.torque_max[2]", "0.0", "must be > 0"),
    ("sample_time = 0.01", "sample_time = 0", "controller.sample_time", "0.0", "must be > 0"),
    ("horizon_steps = 5", "horizon_steps = 0", "controller.horizon_steps", "0",
     "must be >= 1"),
    ("R = [0.01, 0.01, 0.01]", "R = [0.01, 0.0, 0.01]", "controller.R[1]", "0.0",
     "must be > 0"),
    # The loader refuses positive gains (test_certificates builds one by dataclasses.replace).
    ("K_angle = [-0.5, -0.5, -0.5]", "K_angle = [0.5, -0.5, -0.5]", "controller.K_angle[0]",
     "0.5", "must be < 0"),
    ("K_rate = [-0.8, -0.8, -0.8]", "K_rate = [-0.8, -0.8, 0.0]", "controller.K_rate[2]",
     "0.0", "must be < 0"),
])
def test_out_of_range(tmp_path, old, new, key, shown, reason):
    assert_names(config_error(tmp_path, edited(old, new)), key, shown, reason)


@pytest.mark.parametrize("key", ["terminal_backoff", "state_backoff"])
def test_out_of_range_in_an_optional_table(tmp_path, key):
    text = with_rti(f"{key} = 0.7\n")
    assert_names(config_error(tmp_path, text), f"rti.{key}", "0.7", "must be in [0, 0.5)")


@pytest.mark.parametrize("value", ["0.0", "1.5"])
def test_the_slack_decay_is_refused_outside_its_range(tmp_path, value):
    text = with_rti(f"state_slack_decay = {value}\n")
    assert_names(config_error(tmp_path, text), "rti.state_slack_decay", value,
                 "must be in [0.01, 1]")


def test_the_slack_decay_is_read(tmp_path):
    assert load_text(tmp_path, PAPER_TEXT).rti.state_slack_decay == 1.0
    config = load_text(tmp_path, with_rti("state_slack_decay = 0.3\n"))
    assert config.rti.state_slack_decay == 0.3


@pytest.mark.parametrize("value", ["29", "0", "-5", "1000001"])
def test_the_work_budget_is_refused_outside_its_range(tmp_path, value):
    text = with_rti(f"max_work = {value}\n")
    assert_names(config_error(tmp_path, text), "rti.max_work", value,
                 "must be in [30, 1000000]")


def test_the_work_budget_is_an_integer(tmp_path):
    text = with_rti("max_work = 90.5\n")
    assert_names(config_error(tmp_path, text), "rti.max_work", "90.5", "expected an integer")


def test_the_work_budget_default_and_value(tmp_path):
    assert load_text(tmp_path, PAPER_TEXT).rti.max_work == "auto"
    assert load_config(PAPER_TOML).rti.max_work == 90  # examples/paper.toml's budget
    assert load_text(tmp_path, with_rti("max_work = 200\n")).rti.max_work == 200
    assert load_text(tmp_path, with_rti('max_work = "none"\n')).rti.max_work == "none"
    assert load_text(tmp_path, with_rti('max_work = "auto"\n')).rti.max_work == "auto"


@pytest.mark.parametrize("value", ['"fast"', '"AUTO"', '""'])
def test_the_work_budget_takes_only_its_words(tmp_path, value):
    text = with_rti(f"max_work = {value}\n")
    assert_names(config_error(tmp_path, text), "rti.max_work", repr(value.strip('"')),
                 "expected a number or one of 'auto', 'none'")


def test_the_two_back_offs_are_read_apart(tmp_path):
    config = load_text(tmp_path, with_rti("state_backoff = 0.02\n"))
    assert (config.rti.state_backoff, config.rti.terminal_backoff) == (0.02, 0.05)
    assert load_text(tmp_path, PAPER_TEXT).rti.state_backoff == 0.04  # paper.toml's margin


@pytest.mark.parametrize("name", ["Paper_Quad", "1quad", "paper-quad", "", "quad name"])
def test_bad_name(tmp_path, name):
    text = edited('name = "paper_quad"', f'name = "{name}"')
    assert_names(config_error(tmp_path, text), "name", repr(name),
                 "must match [a-z][a-z0-9_]* (it is the C prefix)")


def test_name_of_wrong_type(tmp_path):
    text = edited('name = "paper_quad"', "name = 7")
    assert_names(config_error(tmp_path, text), "name", "7", "must match [a-z][a-z0-9_]*")


def test_bad_terminal_weight(tmp_path):
    text = PAPER_TEXT + 'terminal_weight = "exact"\n'
    assert_names(config_error(tmp_path, text), "controller.terminal_weight", "'exact'",
                 "must be one of 'continuous', 'discrete'")


def test_terminal_weight_of_wrong_type(tmp_path):
    text = PAPER_TEXT + "terminal_weight = 1\n"
    assert_names(config_error(tmp_path, text), "controller.terminal_weight", "1",
                 "expected a string")


@pytest.mark.parametrize("weight", ["continuous", "discrete"])
def test_terminal_weight_accepted(tmp_path, weight):
    config = load_text(tmp_path, PAPER_TEXT + f'terminal_weight = "{weight}"\n')
    assert config.controller.terminal_weight == weight


@pytest.mark.parametrize("value", ["0.5", "0.0", "-3.0", "2000000.0"])
def test_bad_terminal_weight_scale(tmp_path, value):
    text = PAPER_TEXT + f"terminal_weight_scale = {value}\n"
    assert_names(config_error(tmp_path, text), "controller.terminal_weight_scale", value,
                 "must be in [1, 1e6] (below 1 the terminal decrease condition can fail)")


def test_terminal_weight_scale_of_wrong_type(tmp_path):
    text = PAPER_TEXT + 'terminal_weight_scale = "ten"\n'
    assert_names(config_error(tmp_path, text), "controller.terminal_weight_scale", "'ten'",
                 "expected a number")


def test_terminal_weight_scale_default_and_value(tmp_path):
    assert load_text(tmp_path, PAPER_TEXT).controller.terminal_weight_scale == 1.0
    config = load_text(tmp_path, PAPER_TEXT + "terminal_weight_scale = 10\n")
    assert config.controller.terminal_weight_scale == 10.0


def test_unreadable_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert_names(info.value, "(file)", repr(str(path)), "cannot read the file")
    assert "No such file or directory" in str(info.value)


def test_invalid_toml(tmp_path):
    path = tmp_path / "config.toml"
    path.write_text(edited("rate_max = 2.0", "rate_max = = 2.0"), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert_names(info.value, "(file)", repr(str(path)), "not valid TOML")


def test_message_names_the_file(tmp_path):
    error = config_error(tmp_path, edited("rate_max = 2.0", "rate_max = -2.0"))
    assert str(error).startswith(f"{tmp_path / 'config.toml'}: constraints.rate_max = -2.0: ")


def test_with_changes_validates_like_a_file():
    config = load_config(PAPER_TOML)
    assert config.with_changes(terminal_weight="continuous").controller.terminal_weight == \
        "continuous"
    with pytest.raises(ConfigError) as info:
        config.with_changes(K_rate=(-0.8, 0.1, -0.8))
    assert_names(info.value, "controller.K_rate[1]", "0.1", "must be < 0")


@pytest.mark.parametrize("text, reason", [
    (None, "cannot read the file"),
    ("name = [", "not valid TOML"),
    (edited("angle_max_deg = 5.0", "angle_max_deg = 120.0"), "must be in (0, 90)"),
])
def test_cli_reports_bad_config_in_one_line(tmp_path, text, reason):
    path = tmp_path / "config.toml"
    if text is not None:
        path.write_text(text, encoding="utf-8")
    result = subprocess.run([sys.executable, "-m", "attitude_nmpc.cli", "design", str(path)],
                            capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("attitude-nmpc: error: ")
    assert reason in lines[0]
    assert "Traceback" not in result.stderr


def test_a_renamed_key_names_its_new_name(tmp_path):
    path = tmp_path / "config.toml"
    path.write_text(with_rti("multiplier_iterations = 4\n"), encoding="utf-8")
    with pytest.raises(ConfigError) as error:
        load_config(path)
    assert str(error.value) == (f"{path}: rti.multiplier_iterations = 4: renamed to "
                                "rti.multiplier_steps")
