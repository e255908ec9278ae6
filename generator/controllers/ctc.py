"""The "ctc" baseline: the computed-torque law (7)-(8) with mu = K (x - x_e), saturated.

It is the local controller of the terminal set and the last rung of the fallback ladder
(status FALLBACK_LAW): each axis is clipped to |u_i| <= torque_max_i. Users can run it as a
baseline, and the closed-loop tests use it because it needs no solver. With an [actuator]
table it is the lag's terminal law (model.lag_terminal_law) on [x, tau_hat], the applied
torque's estimate carried forward from its own commands through the exact lag as python-rti
carries it (tau_hat <- a tau_hat + (1 - a) u, a = exp(-delta / T), from zero).
"""
from __future__ import annotations

import time

import numpy as np

from attitude_nmpc import statuses
from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import as_array, build_model
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers.heading import toward_heading


class CtcController:
    name = "ctc"

    def __init__(self, config: Config):
        self.design = design(config)
        self._ctc = build_model(config, self.design).ctc
        self.torque_max = np.array(config.constraints.torque_max)
        self.lag_factor = (None if config.actuator is None else config.actuator.sample_factor(
            config.controller.sample_time))
        self.reset()

    def reset(self) -> None:
        """Without the lag the law has no memory; with it, the estimate starts at zero."""
        self.applied_torque = None if self.lag_factor is None else np.zeros(3)

    def step(self, x: np.ndarray, eta_d: np.ndarray) -> StepResult:
        start = time.perf_counter()
        eta_d = toward_heading(eta_d, x)  # the short way (generator/controllers/heading.py)
        state = x if self.applied_torque is None else np.concatenate([x, self.applied_torque])
        u_ctc = as_array(self._ctc(state, eta_d))
        u = np.clip(u_ctc, -self.torque_max, self.torque_max)
        if self.applied_torque is not None:
            self.applied_torque = self.lag_factor * self.applied_torque + (1 - self.lag_factor) * u
        eps = self.design.eps(eta_d)
        solve_us = 1e6 * (time.perf_counter() - start)
        return StepResult(u=u, status=statuses.FALLBACK_LAW, eps=eps, solve_us=solve_us,
                          solves=0, details={"u_ctc": u_ctc})


def make(config: Config) -> CtcController:
    return CtcController(config)
