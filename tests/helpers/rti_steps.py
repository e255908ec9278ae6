"""Helpers for tests that look into python-rti's steps: whether a step solved no subproblem
(the budget exit of docs/method.md §8.11), the conditioning of a subproblem's QP, and a
lockstep pair that reports each step."""
import numpy as np

from attitude_nmpc.problem import qp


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
