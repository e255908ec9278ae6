"""Rung 1 of the ladder (the certified plan, shifted) only while the state keeps the angle and
rate limits its rollout was certified with and the shifted plan's rollout from it still
passes the check (docs/method.md §9, §12.6): off the plan's prediction (moving outward faster
than the torque can stop, or beyond a limit) the certified plan is dropped and the
subproblem's plan applied. python-rti and the generated C (double) take the same rungs with
the same torques."""
import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.controllers.python_rti import PythonRtiController

from helpers.paths import PAPER_TOML
from helpers.rti_steps import riding_the_limits

ETA_D = np.array([0.02, 0.0, 0.05])
START = np.array([0.01, -0.01, 0.0, 0.1, 0.0, 0.0])


def ladder(controller, config):
    """Statuses and torques: a certified step, then the same set point from a state within the
    limits that moves outward faster than the torque can stop, then from beyond phi_max."""
    angle_max = config.constraints.angle_max
    within = np.array([0.98 * angle_max, 0.0, 0.0, 1.9, 0.0, 0.0])
    beyond = np.array([1.5 * angle_max, 0.0, 0.0, 0.0, 0.0, 0.0])
    return [controller.step(x, ETA_D) for x in (START, within, beyond)]


def test_python_rti_drops_the_shifted_plan_beyond_the_limits():
    # without the work budget: the subproblem from beyond phi_max runs to its end
    config = riding_the_limits(load_config(PAPER_TOML))
    controller = PythonRtiController(config)
    steps = ladder(controller, config)
    # Within the limits, the shifted plan's rollout from `within` leaves them: dropped
    # (before the check of its rollout it was applied, status 1).
    assert [s.status for s in steps] == [statuses.CERTIFIED, statuses.FALLBACK_UNCERTIFIED,
                                         statuses.FALLBACK_UNCERTIFIED]
    assert controller.certified_plan is None


@pytest.mark.slow  # builds the C controller
def test_the_c_controller_takes_the_same_rungs(tmp_path):
    config = riding_the_limits(load_config(PAPER_TOML))
    python = ladder(PythonRtiController(config), config)
    c = ladder(CRtiController(config, build_root=tmp_path), config)
    assert [s.status for s in c] == [s.status for s in python]
    u_max = np.asarray(config.constraints.torque_max)
    for a, b in zip(python, c):
        assert np.max(np.abs(a.u - b.u) / u_max) < 1e-9
