"""examples/crazyflie.toml without the motors' lag: its vehicle, limits and weights on the
6-state model, for the tests of the code paths without an [actuator] table (the rigid-body
model, its kernels, the motor-level plant against the body-torque plant, ...)."""
from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

from attitude_nmpc.config import Config, load_config

from helpers.paths import CRAZYFLIE_TOML

LAG_TABLES = ("actuator", "disturbance")  # what crazyflie.toml adds to the rigid body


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


def write_without_lag(directory: Path, name: str = "crazyflie_no_lag.toml") -> Path:
    """crazyflie.toml without [actuator] and [disturbance], written to directory/name (for the
    command line)."""
    path = Path(directory) / name
    path.write_text(text_without(), encoding="utf-8")
    return path


def without_lag() -> Config:
    """crazyflie.toml's configuration without [actuator] and [disturbance]."""
    config = load_config(CRAZYFLIE_TOML)
    assert config.actuator is not None and config.disturbance is not None
    return replace(config, actuator=None, disturbance=None)
