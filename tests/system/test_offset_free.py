"""The figures of issue 12 for the generated C controller (double) with the [disturbance]
table on examples/paper.toml (25 % of torque_max), on the true plant:

- holding a set point 15 s under a constant torque of 20 % of torque_max (all eight sign
  patterns): the mean angle error over the last 0.5 s below 0.01 deg on every axis, and the
  angle and rate limits held at every sample (relative 1e-6, metrics.VIOLATION_TOLERANCE);
  the same with input_delay_steps = 1 and a one-sample delay on the plant;
- with inertia mismatch of 30 % per axis as well: angle and rate within 2 % of their bounds;
- with the table and no disturbance: the RMS tracking error on `paper` within 10 % of the
  nominal controller's, per axis.
Measured: offsets of about 1e-12 deg (the observer converges to the torque, and the plant
integrator's error is below 1e-10 per sample), constraint ratios of at most 0.95.
"""
import itertools
import math

import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.metrics import compute_metrics
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import Scenario, paper

from helpers.disturbance import paper_with_disturbance
from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # generated C built, 1500-step closed loops

OFFSET_DEG = 0.01  # issue 12
SIGNS = list(itertools.product((1.0, -1.0), repeat=3))  # any sign per axis
MISMATCH = [(1.3, 0.7, 1.3), (0.7, 1.3, 0.7)]


@pytest.fixture(scope="module")
def build_root(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


@pytest.fixture(scope="module")
def configs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cfg")
    return {delay: load_config(paper_with_disturbance(folder, f"paper_dist{delay}", delay))
            for delay in (0, 1)}


def hold(config):
    a = config.constraints.angle_max
    return Scenario("hold", config.controller.sample_time, np.array([0.0]),
                    np.array([[0.5 * a, -0.5 * a, math.radians(10.0)]]), 1500)


def run_hold(config, build_root, signs, delay, inertia=(1.0, 1.0, 1.0)):
    d = 0.2 * np.array(config.constraints.torque_max) * np.array(signs)
    options = PlantOptions(disturbance=tuple(d), input_delay=bool(delay),
                           inertia_mismatch=inertia)
    controller = CRtiController(config, "double", build_root=build_root)
    trajectory = run_closed_loop(config, controller, hold(config), plant_options=options,
                                 progress=False)
    return compute_metrics(trajectory, config), trajectory


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("signs", SIGNS)
def test_no_offset_and_the_limits_held_under_a_constant_torque(configs, build_root, signs,
                                                               delay):
    metrics, trajectory = run_hold(configs[delay], build_root, signs, delay)
    assert np.all(np.abs(metrics["final_mean_error_deg"]) < OFFSET_DEG), metrics
    assert all(n == 0 for n in metrics["constraint_violations"].values()), metrics
    d = 0.2 * np.array(configs[delay].constraints.torque_max) * np.array(signs)
    # the estimate has converged to the torque (to the plant integrator's error)
    np.testing.assert_allclose(trajectory.details["disturbance"][-1], d, rtol=1e-6)


@pytest.mark.parametrize("inertia", MISMATCH)
def test_angle_and_rate_within_two_percent_with_inertia_mismatch(configs, build_root, inertia):
    metrics, _ = run_hold(configs[0], build_root, SIGNS[0], 0, inertia)
    ratios = metrics["max_constraint_ratio"]
    assert max(ratios[k] for k in ("phi", "theta", "omega_x", "omega_y")) <= 1.02, ratios
    assert np.all(np.abs(metrics["final_mean_error_deg"]) < OFFSET_DEG), metrics


def test_the_estimator_costs_no_nominal_tracking(configs, build_root):
    nominal = load_config(PAPER_TOML)
    rms = {}
    for key, config in (("nominal", nominal), ("table", configs[0])):
        controller = CRtiController(config, "double", build_root=build_root)
        trajectory = run_closed_loop(config, controller, paper(config), progress=False)
        rms[key] = np.array(compute_metrics(trajectory, config)["rms_angle_error_deg"])
    assert np.all(np.abs(rms["table"] - rms["nominal"]) <= 0.10 * rms["nominal"]), rms
