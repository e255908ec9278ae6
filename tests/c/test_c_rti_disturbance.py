"""The generated C controller with a [disturbance] table (issue 12): the observer's state in
the workspace, <name>_init starting it at zero, <name>_info reporting disturbance[3] and the
reset, the same <name>_step signature, and the lockstep with python-rti at 1e-9 u_max
(double) with the estimator at work (a constant disturbance torque on the plant)."""
import math

import numpy as np
import pytest

from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.simulation.scenarios import Scenario
from attitude_nmpc.verify import lockstep_rti as lockstep

from helpers.disturbance import paper_with_disturbance
from helpers.paths import PAPER_TOML
from helpers.public_headers import RTI_DISTURBANCE_PUBLIC, leaks

pytestmark = pytest.mark.slow  # generated C built and run, whole closed loops


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    return load_config(paper_with_disturbance(tmp_path_factory.mktemp("cfg")))


@pytest.fixture(scope="module")
def build_root(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


def twenty_percent(config, signs=(1.0, -1.0, 1.0)):
    return 0.2 * np.array(config.constraints.torque_max) * np.array(signs)


def hold(config, steps=1500):
    a = config.constraints.angle_max
    return Scenario("hold", config.controller.sample_time, np.array([0.0]),
                    np.array([[0.5 * a, -0.5 * a, math.radians(10.0)]]), steps)


def test_the_generated_files_carry_the_observer(config, tmp_path):
    written = {p.name: p for p in codegen_rti.generate(config, tmp_path)}
    assert "observer.c" in written
    config_h = written["paper_dist_config.h"].read_text()
    data_c = written["paper_dist_data.c"].read_text()
    assert "#define PAPER_DIST_DISTURBANCE_MAX {" in config_h  # the user's bound on d_hat
    assert ".observer_gain = {" in data_c and ".disturbance_max = PAPER_DIST_DISTURBANCE_MAX" \
        in data_c
    assert leaks(tmp_path, "paper_dist", RTI_DISTURBANCE_PUBLIC) == {
        "internal macros in the public headers": [], "public macros missing": []}
    assert "#define NMPC_RTI_DISTURBANCE 1" in written["nmpc_rti_config.h"].read_text()
    assert "observer.c" in written["CMakeLists.txt"].read_text()
    # the same <name>_step as without the table
    nominal = load_config(PAPER_TOML)
    step = lambda c: next(f.header() for f in codegen_rti.api(
        codegen_rti.layout(c, "x", "double")).functions if f.name == "x_step")
    assert step(config) == step(nominal)


@pytest.mark.parametrize("precision", ["double", "float"])
def test_init_starts_at_zero_and_info_reports_the_estimate(config, build_root, precision):
    c = CRtiController(config, precision, build_root=build_root)
    ws = c.internal
    assert list(ws.disturbance) == [0.0, 0.0, 0.0] and ws.has_observation == 0
    d_true = twenty_percent(config)
    x = np.zeros(6)
    first = c.step(x, np.zeros(3))
    np.testing.assert_array_equal(first.details["disturbance"], np.zeros(3))
    # The vehicle at rest feels d_true: the rate prediction error makes d_hat move toward it.
    x[3:] = d_true / np.array(config.vehicle.inertia) * config.controller.sample_time
    x[3:] += first.u / np.array(config.vehicle.inertia) * config.controller.sample_time
    second = c.step(x, np.zeros(3))
    d_hat = second.details["disturbance"]
    np.testing.assert_array_equal(d_hat, np.array(list(ws.disturbance)))
    assert np.all(np.sign(d_hat) == np.sign(d_true)) and np.all(np.abs(d_hat) < np.abs(d_true))
    assert second.details["disturbance_reset"] == 0.0
    c.reset()
    assert list(ws.disturbance) == [0.0, 0.0, 0.0] and ws.has_observation == 0


def test_a_non_finite_estimate_is_reset_and_reported(config, build_root):
    c = CRtiController(config, "double", build_root=build_root)
    c.step(np.zeros(6), np.zeros(3))
    for i in range(3):
        c.internal.acted_u[i] = 1e308  # a corrupted torque record: the prediction overflows
    result = c.step(np.zeros(6), np.zeros(3))
    assert result.details["disturbance_reset"] == 1.0
    np.testing.assert_array_equal(result.details["disturbance"], np.zeros(3))
    assert np.all(np.isfinite(result.u))
    assert np.all(np.abs(result.u) <= np.array(config.constraints.torque_max))
    assert c.step(np.zeros(6), np.zeros(3)).details["disturbance_reset"] == 0.0


def test_double_lockstep_with_the_estimator_on_the_paper_scenario(config, build_root):
    # Rounding differences of a few 1e-16 amplified by the QP's conditioning, as without the
    # table (lockstep_rti.py): measured 5e-12 u_max on u, 3e-12 on d_hat.
    report = lockstep.double_lockstep(config, build_root=build_root, progress=False,
                                      disturbance=twenty_percent(config))
    assert report.passed, report.summary()
    assert report.max_du_ratio <= lockstep.DOUBLE_TOLERANCE
    assert report.max_dd_ratio <= lockstep.DOUBLE_TOLERANCE
    assert report.status_mismatches == 0 and report.first_iterate_difference is None
    assert report.max_dd_ratio > 0.0 or report.max_du_ratio > 0.0  # both really compared


def test_double_lockstep_with_the_estimator_and_the_input_delay(config, build_root):
    delayed = config.with_changes(input_delay_steps=1)
    report = lockstep.double_lockstep(delayed, build_root=build_root, progress=False,
                                      scenario=hold(delayed, 600),
                                      disturbance=twenty_percent(delayed, (-1.0, 1.0, -1.0)))
    assert report.passed, report.summary()
    assert report.max_dd_ratio <= lockstep.DOUBLE_TOLERANCE
    assert report.status_mismatches == 0
