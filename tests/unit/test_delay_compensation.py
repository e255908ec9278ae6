"""[controller] input_delay_steps = 1: the controller plans from the state one sample ahead,
for a plant that applies each torque one sample late."""
import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.config import ConfigError, load_config
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.verify.lockstep_rti import double_lockstep
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import paper, steps

from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

CONFIG = load_config(PAPER_TOML)
DELAYED = PlantOptions(input_delay=True)


def test_only_zero_or_one_sample_of_delay(tmp_path):
    path = tmp_path / "delay.toml"
    path.write_text(PAPER_TOML.read_text().replace(
        "horizon_steps = 5", "horizon_steps = 5\ninput_delay_steps = 2"))
    with pytest.raises(ConfigError, match=r"controller.input_delay_steps = 2: must be 0 or 1"):
        load_config(path)


def test_compensation_keeps_the_delayed_loop_within_its_bounds():
    cons = CONFIG.constraints
    compensated = CONFIG.with_changes(input_delay_steps=1)
    tr = run_closed_loop(compensated, PythonRtiController(compensated), steps(compensated),
                         plant_options=DELAYED, progress=False)
    # As without delay (test_python_rti): the state bounds within the 1e-3 backoff.
    assert np.max(np.abs(tr.eta[:, :2])) <= cons.angle_max * (1 + 1e-3)
    assert np.max(np.abs(tr.omega[:, :2])) <= cons.rate_max * (1 + 1e-3)
    assert np.count_nonzero(tr.status == statuses.CERTIFIED) >= 0.85 * tr.steps
    # Without compensation the same plant leaves the bounds (measured: |phi| 1.19 angle_max
    # on the paper scenario; 1.8 before the ladder kept the shifted plan only within the
    # limits, docs/method.md §9).
    blind = run_closed_loop(CONFIG, PythonRtiController(CONFIG), paper(CONFIG),
                            plant_options=DELAYED, progress=False)
    assert np.max(np.abs(blind.eta[:, :2])) > 1.1 * cons.angle_max


def test_c_controller_compensates_like_python_rti():
    compensated = CONFIG.with_changes(input_delay_steps=1)
    report = double_lockstep(compensated, steps=500, progress=False)
    assert report.passed, report.summary()
    assert report.certified_c == report.steps
