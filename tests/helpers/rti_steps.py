"""Helpers for tests that look into python-rti's steps: whether a step solved no subproblem
(the budget exit of docs/method.md §8.11), the conditioning of a subproblem's QP, a
lockstep pair that reports each step, and the configuration of before the rows' margin."""
import dataclasses

import numpy as np

from attitude_nmpc.reference import qp


def solved_nothing(trace) -> bool:
    """Did the step of this RtiTrace end with no subproblem solved (a budget exit)?"""
    return trace.subproblems[-1].result.status not in (qp.SOLVED, qp.INEXACT, qp.PENALIZED)


def hessian_condition(subproblem) -> float:
    """cond of the Hessian H + 2 lam Lq'Lq of a subproblem's last QP."""
    H, Lq = subproblem.qcqp.H, subproblem.qcqp.Lq
    return float(np.linalg.cond(H + 2.0 * subproblem.result.lam * Lq.T @ Lq))


class ObservedPair:
    """A lockstep pair (or any controller) for run_closed_loop that calls after_step(pair)
    after each of its steps."""

    def __init__(self, pair, after_step):
        self._pair, self._after_step = pair, after_step

    def __getattr__(self, name):
        return getattr(self._pair, name)

    def step(self, x, eta_d):
        result = self._pair.step(x, eta_d)
        self._after_step(self._pair)
        return result


def riding_the_limits(config):
    """The configuration with the rows' former back-off (1 %) and no work budget: the plans
    ride the limits and the state rows are often out of reach, as before the defaults of
    docs/method.md §8.11 (4 %, 90 work units), with which `jumps` of crazyflie.toml (without its
    lag) has one least-violation step. For the tests of the relaxed levels' logic."""
    return dataclasses.replace(config, rti=dataclasses.replace(
        config.rti, state_backoff=0.01, max_work=100000))
