"""scripts/compare_motors.py's `jumps` by axis: each case flies the jumps' own set points on
its axes and holds the others level, at the jumps' times."""
import importlib.util
import sys

import numpy as np

from attitude_nmpc.config import load_config
from attitude_nmpc.simulation.scenarios import by_name

from helpers.paths import CRAZYFLIE_TOML, REPO

SPEC = importlib.util.spec_from_file_location("compare_motors",
                                              REPO / "scripts" / "compare_motors.py")
COMPARE_MOTORS = importlib.util.module_from_spec(SPEC)
sys.modules[SPEC.name] = COMPARE_MOTORS
SPEC.loader.exec_module(COMPARE_MOTORS)


def test_jumps_by_axis_keeps_the_named_axes_and_levels_the_others():
    config = load_config(CRAZYFLIE_TOML)
    full = by_name("jumps", config, None)
    cases = dict(COMPARE_MOTORS.jumps_by_axis(config))
    kept = {"jumps, roll, pitch only": (0, 1), "jumps, roll only": (0,), "jumps, yaw only": (2,)}
    assert set(cases) == set(kept)
    for label, axes in kept.items():
        scenario = cases[label]
        assert np.array_equal(scenario.times, full.times)
        assert scenario.length == full.length and scenario.sample_time == full.sample_time
        for axis in range(3):
            expected = full.setpoints[:, axis] if axis in axes else 0.0
            assert np.array_equal(scenario.setpoints[:, axis],
                                  np.broadcast_to(expected, full.setpoints[:, axis].shape))
        # the held axes really move in the full scenario, so the case differs from it
        assert np.any(full.setpoints[:, [a for a in range(3) if a not in axes]] != 0)
