"""The generated C controller: generate -> build -> cffi, against python-rti."""
import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.controllers.python_rti import PythonRtiController

from conftest import PAPER_TOML


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module")
def c_double(config, tmp_path_factory):
    return CRtiController(config, "double", build_root=tmp_path_factory.mktemp("build"))


def test_first_steps_equal_python_rti(config, c_double):
    python = PythonRtiController(config)
    c_double.reset()
    x = np.array([0.01, -0.02, 0.1, 0.2, -0.1, 0.3])
    eta_d = np.array([0.03, 0.02, 0.2])
    u_max = np.array(config.constraints.torque_max)
    for _ in range(5):
        a, b = python.step(x, eta_d), c_double.step(x, eta_d)
        # Same operations in double; only the summation order of the condensing and the QP's
        # dot products differ (numpy/BLAS vs loops): differences of a few 1e-16 relative,
        # amplified by the QP's conditioning; 1e-9 u_max is the lockstep contract.
        assert np.all(np.abs(a.u - b.u) <= 1e-9 * u_max)
        assert (a.status, a.qp_solves) == (b.status, b.qp_solves)
        assert a.details["qp_iterations"] == b.details["qp_iterations"]
        x = np.asarray(python.model.rk4(x, a.u), dtype=float).ravel()
