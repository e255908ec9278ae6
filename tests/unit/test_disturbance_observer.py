"""The disturbance observer's step (reference/observer.py): its contraction at the hover, the
clamp to the bound, the reset of a non-finite estimate; and python-rti running it."""
from dataclasses import replace

import numpy as np
import pytest

from attitude_nmpc import api
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.problem.model import as_array, build_model
from attitude_nmpc.reference.observer import observe

from helpers.disturbance import paper_with_disturbance

pytestmark = pytest.mark.slow  # the observer's design grids the envelope (about 3 s)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    config = load_config(paper_with_disturbance(tmp_path_factory.mktemp("cfg")))
    design = api.design(config)
    return config, design, build_model(config, design)


def test_one_step_contracts_the_error_by_the_pole_at_the_hover(setup):
    """From rest, with the model as the plant: e_1 = (I - K_o G_bar) e_0, and at the hover
    I - K_o G_0 = p I. G_bar differs from G_0 by the rotation during one sample (angles of
    ~1e-5 rad): the ratio is p to 1e-3 (measured: within 1e-3 on each axis)."""
    config, design, model = setup
    estimator = design.estimator
    d_true = 0.5 * estimator.bound * np.array([1.0, -1.0, 1.0])
    u = np.array([1e-4, 0.0, 0.0])
    x0 = np.zeros(6)
    x1 = as_array(model.rk4(x0, u + d_true))
    d_hat, reset = observe(model, estimator, np.zeros(3), x0, u, x1)
    assert not reset
    np.testing.assert_allclose((d_true - d_hat) / d_true, estimator.pole, rtol=1e-3)


def test_the_estimate_is_clamped_to_the_bound(setup):
    config, design, model = setup
    estimator = design.estimator
    x_far = np.array([0.0, 0.0, 0.0, 50.0, -50.0, 50.0])  # a huge rate prediction error
    d_hat, reset = observe(model, estimator, np.zeros(3), np.zeros(6), np.zeros(3), x_far)
    assert not reset
    np.testing.assert_array_equal(d_hat, estimator.bound * np.array([1.0, -1.0, 1.0]))


def test_a_non_finite_estimate_is_reset_to_zero(setup):
    config, design, model = setup
    huge = np.full(3, 1e308)  # overflows the prediction: inf - inf somewhere, or inf
    d_hat, reset = observe(model, design.estimator, np.zeros(3), np.zeros(6), huge, np.zeros(6))
    assert reset
    np.testing.assert_array_equal(d_hat, np.zeros(3))


def test_python_rti_starts_at_zero_and_reports_the_estimate(setup):
    config, design, model = setup
    assert PythonRtiController(config).design.estimator is not None  # procedure.design: None
    controller = PythonRtiController(config, design, model)
    first = controller.step(np.zeros(6), np.zeros(3))
    np.testing.assert_array_equal(first.details["disturbance"], np.zeros(3))
    assert first.details["disturbance_reset"] == 0.0
    # The model's own next state under a torque it did not apply: the estimate moves by
    # (1 - p) of it, less than the bound.
    d_true = np.array([2e-4, -2e-4, 1e-4])
    x1 = as_array(model.rk4(np.zeros(6), first.u + d_true))
    second = controller.step(x1, np.zeros(3))
    np.testing.assert_allclose(second.details["disturbance"], (1 - design.estimator.pole)
                               * d_true, rtol=1e-2)
    controller.reset()
    np.testing.assert_array_equal(controller.d_hat, np.zeros(3))


def test_without_the_table_python_rti_has_no_estimate(setup):
    config, _, _ = setup
    nominal = replace(config, disturbance=None)
    result = PythonRtiController(nominal).step(np.zeros(6), np.zeros(3))
    assert "disturbance" not in result.details
