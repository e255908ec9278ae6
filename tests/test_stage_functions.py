"""The code-generation stage functions (stage_functions.py) against the model they are built
from: the same RK4 step and the same Jacobians, with fewer operations."""
from __future__ import annotations

import numpy as np
import pytest

from attitude_nmpc import stage_functions
from attitude_nmpc.casadi_c import dense_row_major
from attitude_nmpc.config import load_config
from attitude_nmpc.design import design
from attitude_nmpc.model import build_model
from conftest import CRAZYFLIE_TOML, PAPER_TOML
from test_model import random_states


@pytest.fixture(scope="module", params=[PAPER_TOML, CRAZYFLIE_TOML], ids=["paper", "crazyflie"])
def vehicle(request):
    config = load_config(request.param)
    return config, build_model(config, design(config))


def test_rk4_jacobians_equal_the_model_s(vehicle):
    config, model = vehicle
    stage = stage_functions.rk4_jacobians(model)
    torque_max = np.array(config.constraints.torque_max)
    rng = np.random.default_rng(11)
    for x in random_states(rng, 200):
        u = rng.uniform(-1, 1, 3) * torque_max
        x_next, A, B = (np.array(v) for v in stage(x, u))
        x_ref, A_ref, B_ref = (np.array(v) for v in model.rk4_jacobians(x, u))
        # x_next is the model's RK4 expression itself: the same operations, bit for bit.
        np.testing.assert_array_equal(x_next, np.array(model.rk4(x, u)))
        # The same chain rule in another order: each entry is a sum of some hundred rounded
        # products no larger than the largest entry, so the two agree to a few hundred eps
        # of it (measured: below 3 eps).
        np.testing.assert_allclose(A, A_ref, rtol=0, atol=1e-13 * np.abs(A_ref).max())
        np.testing.assert_allclose(B, B_ref, rtol=0, atol=1e-13 * np.abs(B_ref).max())


def test_rk4_jacobians_need_fewer_operations(vehicle):
    _, model = vehicle
    ours = dense_row_major("stage", stage_functions.rk4_jacobians(model)).n_instructions()
    casadi = dense_row_major("model", model.rk4_jacobians).n_instructions()
    # Measured on the paper's vehicle: 2360 against 3993 operations.
    assert ours < 0.65 * casadi
