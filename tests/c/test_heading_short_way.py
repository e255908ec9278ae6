"""Every controller turns the short way in yaw (generator/controllers/heading.py; C:
nearest_heading in c_runtime/common/nmpc_controller.h): a set point a whole number of turns
away from another flies the same closed loop, and a set point 2 pi - 0.3 rad away from the
vehicle's yaw is a turn of -0.3 rad."""
import math

import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.scenarios import Scenario

from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # C builds and closed loops: seconds each

CONFIG = load_config(PAPER_TOML)
U_MAX = np.array(CONFIG.constraints.torque_max)
TURN = -0.3  # rad, the short way
# s of closed loop: 3 s, in which the slowest of them, the CTC law with paper.toml's -2 / -2,
# turns 85 % of the way; the Ipopt controllers (a second per step) fly the first 0.4 s.
STEPS = {"c-rti": 300, "python-rti": 300, "ctc": 300, "c-ipopt": 40, "python-ipopt": 40}


def fly(name, psi_d, build_root):
    options = {"build_root": build_root} if name.startswith("c-") else {}
    controller = make_controller(name, CONFIG, **options)
    scenario = Scenario("yaw", CONFIG.controller.sample_time, np.array([0.0]),
                        np.array([[0.0, 0.0, psi_d]]), STEPS[name])
    return run_closed_loop(CONFIG, controller, scenario, STEPS[name], progress=False)


@pytest.mark.parametrize("name", sorted(STEPS))
def test_a_whole_turn_away_is_the_same_heading(name, build_root):
    near = fly(name, TURN, build_root)
    far = fly(name, TURN + 4.0 * math.pi, build_root)
    # The moved set point differs from TURN by the rounding of adding and removing the
    # turns (4e-16 rad), which the closed loop carries at the QPs' condition numbers, as the
    # C-Python lockstep does (its bound 1e-10 u_max). Measured: at most 1.4e-14 rad and
    # 2.3e-12 u_max (the RTI controllers), 5e-16 rad and 5e-18 u_max (the others).
    assert np.max(np.abs(far.eta - near.eta)) <= 1e-12
    assert np.max(np.abs(far.u - near.u) / U_MAX) <= 1e-10
    # The turn is negative (the long way would be +5.98 rad), never past -0.3 by more
    # than a degree.
    yaw = near.eta[:, 2]
    assert np.max(yaw) <= 1e-6 and np.min(yaw) >= TURN - math.radians(1.0)
    assert yaw[-1] < 0.5 * TURN if STEPS[name] == 300 else yaw[-1] < 0.0
