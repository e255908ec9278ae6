#!/usr/bin/env python3
"""The table of docs/figures.md, "The slack's decay" (docs/method.md §8.10): c-rti on `jumps`
with the plant's inertia 10 % off, for each state_slack_decay, in the configuration of
tests/c/test_c_rti_state_soft.py (the plans on the limits: rows' back-off 1 %, no work budget).
Prints per cell the samples beyond a limit, the worst ratio to a limit and the steps of the
fallback law.

    python3 scripts/measure_slack_decay.py
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from attitude_nmpc import statuses  # noqa: E402
from attitude_nmpc.config import load_config  # noqa: E402
from attitude_nmpc.controllers.c_rti import CRtiController  # noqa: E402
from attitude_nmpc.simulation.closed_loop import run_closed_loop  # noqa: E402
from attitude_nmpc.simulation.metrics import constraint_ratios  # noqa: E402
from attitude_nmpc.simulation.plant import PlantOptions  # noqa: E402
from attitude_nmpc.simulation.scenarios import jumps  # noqa: E402
from helpers.limits import STATE_LIMIT_TOLERANCE  # noqa: E402
from helpers.crazyflie import without_lag  # noqa: E402
from helpers.paths import PAPER_TOML  # noqa: E402
from helpers.rti_steps import riding_the_limits  # noqa: E402

# crazyflie.toml without its lag: docs/method.md's table was measured on the 6-state model
ROWS = (("crazyflie.toml", None, True, "double", (1.0, 0.5, 0.3, 0.1)),
        ("paper.toml", PAPER_TOML, False, "double", (1.0, 0.5, 0.3, 0.1)),
        ("crazyflie.toml", None, True, "float", (1.0, 0.3)))


def cell(trajectory, config) -> str:
    ratios = constraint_ratios(trajectory, config)
    keys = ("phi", "theta", "omega_x", "omega_y")
    beyond = sum(int(np.count_nonzero(ratios[k] > 1.0 + STATE_LIMIT_TOLERANCE)) for k in keys)
    worst = max(float(ratios[k].max()) for k in keys)
    law = int(np.count_nonzero(trajectory.status == statuses.FALLBACK_LAW))
    return f"{beyond}, {worst:.2f}, {law}"


def main() -> None:
    for name, path, delay, precision, decays in ROWS:
        base = riding_the_limits(load_config(path) if path else without_lag())
        for scale in (0.9, 1.1):
            plant = PlantOptions(input_delay=delay, inertia_mismatch=(scale,) * 3)
            cells = []
            for decay in decays:
                config = dataclasses.replace(base, rti=dataclasses.replace(
                    base.rti, state_slack_decay=decay))
                controller = CRtiController(config, precision=precision)
                trajectory = run_closed_loop(config, controller, jumps(config), None, plant,
                                             progress=False)
                cells.append(f"decay {decay}: {cell(trajectory, config)}")
            print(f"{name} x {scale}, {precision}: " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
