"""examples/crazyflie.toml without the motors' lag, as it was before the lag: its vehicle,
weights and motors on the 6-state model, at the firmware's 20 deg tilt limit (its angle limit
then; the file now takes 22.5 deg, see its comment) and with its terminal gains of then, -2/-2
(the file's -25/-7 are set for the lag, docs/method.md §12.6). For the tests of the code paths without an
[actuator] table (the rigid-body model, its kernels, the motor-level plant against the
body-torque plant, the relaxed levels, ...), whose figures docs/method.md §7-§11 quotes."""
from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

from attitude_nmpc.config import Config, load_config

from helpers.paths import CRAZYFLIE_TOML

LAG_TABLES = ("actuator", "disturbance")  # what crazyflie.toml adds to the rigid body
LAG_FREE_ANGLE_MAX_DEG = 20.0  # the firmware's tilt limit, crazyflie.toml's before the lag
LAG_FREE_GAIN = -2.0  # every K_angle and K_rate entry before the lag


def text_without(tables=LAG_TABLES, source: Path = CRAZYFLIE_TOML) -> str:
    """source's TOML text with the named tables cut (each from its header line to the next
    table's, its comments included)."""
    kept, skipping = [], False
    for line in source.read_text(encoding="utf-8").splitlines(keepends=True):
        header = re.match(r"\[([A-Za-z_]+)\]\s*$", line)
        if header:
            skipping = header.group(1) in tables
        if not skipping:
            kept.append(line)
    text = "".join(kept)
    assert not any(re.search(rf"^\[{t}\]", text, re.M) for t in tables), "a table was not cut"
    return text


def lag_free_text() -> str:
    """The TOML text of without_lag()."""
    text, count = re.subn(r"^angle_max_deg = .*$", f"angle_max_deg = {LAG_FREE_ANGLE_MAX_DEG}",
                          text_without(), flags=re.M)
    assert count == 1
    for name in ("K_angle", "K_rate"):
        text, count = re.subn(rf"^{name} = .*$", f"{name} = [{LAG_FREE_GAIN}, {LAG_FREE_GAIN}, "
                              f"{LAG_FREE_GAIN}]", text, flags=re.M)
        assert count == 1
    return text


def without_lag() -> Config:
    """crazyflie.toml's configuration without [actuator] and [disturbance], at 20 deg."""
    config = load_config(CRAZYFLIE_TOML)
    assert config.actuator is not None and config.disturbance is not None
    return replace(config, actuator=None, disturbance=None, constraints=replace(
        config.constraints, angle_max_deg=LAG_FREE_ANGLE_MAX_DEG), controller=replace(
        config.controller, K_angle=(LAG_FREE_GAIN,) * 3, K_rate=(LAG_FREE_GAIN,) * 3))
