"""`terminal_weight_scale` on `examples/crazyflie.toml` without its lag (the 6-state model;
docs/method.md §7): its torque weight
makes the plans lazy, and 10 x P pulls them into the terminal set. The generated C controller
(double) on the paper scenario with the one-sample delay its configuration is for: every step
certified, and tracking within 10 % of python-ipopt on the same OCP, where the unscaled weight
leaves more than twice the error."""
import numpy as np
import pytest

from attitude_nmpc import api
from attitude_nmpc.simulation.plant import PlantOptions

from helpers.crazyflie import without_lag

pytestmark = pytest.mark.slow  # C builds and three closed loops of 1500 steps

DELAYED = PlantOptions(input_delay=True)


@pytest.fixture(scope="module")
def config():
    return without_lag()


@pytest.fixture(scope="module")
def runs(config):
    unscaled = config.with_changes(terminal_weight_scale=1.0)
    return {"c-rti": api.simulate(config, "c-rti", "paper", plant=DELAYED).metrics,
            "python-ipopt": api.simulate(config, "python-ipopt", "paper",
                                         plant=DELAYED).metrics,
            "c-rti unscaled": api.simulate(unscaled, "c-rti", "paper", plant=DELAYED).metrics}


def test_the_example_scales_its_terminal_weight(config):
    assert config.controller.terminal_weight_scale == 10.0


def test_every_step_certified_and_tracking_within_ten_percent_of_ipopt(runs):
    rti, ipopt = runs["c-rti"], runs["python-ipopt"]
    assert rti["certified_steps"] == rti["steps"] == 1500  # measured 1500
    rms_rti = np.array(rti["rms_angle_error_deg"])  # measured 1.44 / 1.31 / 1.63 deg
    rms_ipopt = np.array(ipopt["rms_angle_error_deg"])  # 1.38 / 1.26 / 1.53 deg
    assert np.all(np.abs(rms_rti - rms_ipopt) <= 0.10 * rms_ipopt)
    assert all(count == 0 for count in rti["constraint_violations"].values())


def test_the_unscaled_weight_tracks_worse_and_certifies_fewer_steps(runs):
    scaled = np.array(runs["c-rti"]["rms_angle_error_deg"])
    unscaled = np.array(runs["c-rti unscaled"]["rms_angle_error_deg"])  # 3.41 / 3.35 / 3.75
    assert np.all(unscaled > 2.0 * scaled)
    assert runs["c-rti unscaled"]["certified_steps"] < 0.99 * 1500  # measured 1477
