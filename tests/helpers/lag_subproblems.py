"""Subproblems of examples/crazyflie.toml's lag controller (its QPs in double, the literal
sums of subproblem.py with the change of variables of problem/lag_basis.py), at random
linearizations about attitude-like states: for the tests of the lag's QP numerics."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design as run_design
from attitude_nmpc.problem import lag_basis
from attitude_nmpc.problem.model import NU, build_model
from attitude_nmpc.problem.subproblem import SubproblemData, feedback_qp, linearize

from helpers.paths import CRAZYFLIE_TOML


def crazyflie_lag():
    """(config, design, model, data with its basis) of examples/crazyflie.toml."""
    config = load_config(CRAZYFLIE_TOML)
    design = run_design(config)
    model = build_model(config, design)
    data = SubproblemData.from_design(config, design)
    return config, design, model, replace(data, basis=lag_basis.for_controller(
        config, model, data))


def subproblems(design, model, data, count: int, seed: int = 7):
    """count QcqpData: angles within 0.2 rad, rates within 1 rad/s, applied torques within
    half the box, random plans and set points within 0.2 rad."""
    rng = np.random.default_rng(seed)
    u_max = data.u_max
    for _ in range(count):
        x_lin = np.concatenate([rng.uniform(-0.2, 0.2, 3), rng.uniform(-1, 1, 3),
                                rng.uniform(-0.5, 0.5, 3) * u_max])
        plan = rng.uniform(-1, 1, (data.N, NU)) * u_max
        eta_d = rng.uniform(-0.2, 0.2, 3)
        d = np.zeros(NU)
        lin = linearize(model, data, x_lin, plan, d, eta_d)
        yield feedback_qp(data, lin, x_lin, eta_d, design.eps(eta_d), d)
