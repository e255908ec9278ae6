"""The lag's subproblem formed as the C forms it (controllers/lag_qp.py) is subproblem.py's literal
sums to rounding, and the lag's model is the generated C's RK4 step."""
from dataclasses import replace

import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design as run_design
from attitude_nmpc.controllers.lag_qp import LagKernels, LagLinearization
from attitude_nmpc.problem import lag_basis, rk4_sensitivities
from attitude_nmpc.problem.model import NU, as_array, build_model
from attitude_nmpc.problem.subproblem import SubproblemData, feedback_qp, linearize

from helpers.paths import CRAZYFLIE_TOML

pytestmark = pytest.mark.slow  # the design and the CasADi kernels (~5 s)

# The recursions and the literal sums (numpy's BLAS) add the same products in other orders:
# measured at most 6e-16 of the largest entry (H, g, the rows and bounds, Lq, cq). 1e-13
# leaves room for another CPU's BLAS kernel; a wrong block, sign or weight is off by O(1).
RELATIVE = 1e-13


@pytest.fixture(scope="module")
def setup():
    config = load_config(CRAZYFLIE_TOML)  # its lag (72 ms) and its [disturbance] bound
    assert config.actuator is not None and config.disturbance is not None
    design = run_design(config)
    model = build_model(config, design)
    literal = SubproblemData.from_design(config, design)
    literal = replace(literal, basis=lag_basis.for_controller(config, model, literal))
    c_order = replace(literal, lag_kernels=LagKernels.build(model, literal,
                                                            design.lag.inertia))
    return config, design, model, literal, c_order


def _close(a, b, what):
    scale = max(float(np.max(np.abs(b))), 1e-300)
    assert np.max(np.abs(a - b)) <= RELATIVE * scale, (what, float(np.max(np.abs(a - b)) / scale))


def test_the_c_order_qp_is_the_literal_one(setup):
    config, design, model, literal, c_order = setup
    rng = np.random.default_rng(3)
    u_max = literal.u_max
    for trial in range(4):
        x_lin = np.concatenate([rng.uniform(-0.2, 0.2, 3), rng.uniform(-1, 1, 3),
                                rng.uniform(-0.5, 0.5, 3) * u_max])
        x = x_lin + np.concatenate([rng.normal(0, 1e-3, 6), rng.normal(0, 1e-5, 3)])
        plan = rng.uniform(-1, 1, (literal.N, NU)) * u_max
        eta_d = np.array([0.1, -0.15, 0.5]) * trial
        d_lin, d_hat = rng.uniform(-3e-4, 3e-4, NU), rng.uniform(-3e-4, 3e-4, NU)
        eps = design.eps(eta_d)
        expected = feedback_qp(literal, linearize(model, literal, x_lin, plan, d_lin, eta_d),
                               x, eta_d, eps, d_hat)
        lin = linearize(model, c_order, x_lin, plan, d_lin, eta_d)
        assert isinstance(lin, LagLinearization)
        got = feedback_qp(c_order, lin, x, eta_d, eps, d_hat)
        for what in ("H", "g", "A", "lbA", "ubA", "Lq", "cq", "H_w", "Lq_w"):
            _close(getattr(got, what), getattr(expected, what), what)


def test_the_lag_model_steps_as_the_generated_c(setup):
    """model.rk4 and model.rk4_jacobians of the lag are the C's body-rate form with forward
    sensitivities (rk4_sensitivities.rk4_jacobians, which the C's stage functions emit): the same numbers, bit for bit."""
    config, design, model, literal, _ = setup
    c_step = rk4_sensitivities.rk4_jacobians(model, literal.u_max)
    rng = np.random.default_rng(5)
    for _ in range(5):
        x = np.concatenate([rng.uniform(-0.3, 0.3, 6), rng.uniform(-1, 1, 3) * literal.u_max])
        u = rng.uniform(-1, 1, NU) * literal.u_max
        x_next, A, B = (as_array(v) for v in model.rk4_jacobians(x, u))
        c_next, c_A, c_Bu, _, _ = (as_array(v) for v in c_step(x, u))
        assert np.array_equal(as_array(model.rk4(x, u)), c_next)
        assert np.array_equal(x_next, c_next) and np.array_equal(A, c_A)
        assert np.allclose(B * literal.u_max, c_Bu, rtol=1e-15, atol=0)
