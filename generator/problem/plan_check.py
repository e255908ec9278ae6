"""The run-time certificate of a plan: roll it through the nonlinear RK4 model from the
measured state and test the OCP's constraints (12b)-(12c), with no tolerance. With a
[disturbance] table the model sees u + d_hat (subproblem.net_torque) and the stage cost weighs
u + d_hat; the input bound stays on the applied torque u."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import Design
from attitude_nmpc.problem.model import Model, as_array, equilibrium
from attitude_nmpc.problem.subproblem import net_torque


@dataclass(frozen=True)
class PlanCheck:
    certified: bool
    rollout: np.ndarray  # (N+1, 6) (9 with the lag), rollout[0] = the measured state
    angle_ratio: float  # max_k max(|phi_k|, |theta_k|) / angle_max, k = 1..N
    rate_ratio: float  # max_k max(|omega_x,k|, |omega_y,k|) / rate_max, k = 1..N
    input_ratio: float  # max_k,i |u_k,i| / u_max,i
    terminal_ratio: float  # (x_N - x_e)' S (x_N - x_e) / eps^2
    cost: float  # the cost (11) of the plan, discretized: delta sum l(x_k, u_k) + V(x_N)


def rollout(model: Model, x0: np.ndarray, u_plan: np.ndarray,
            d_hat: np.ndarray | None = None) -> np.ndarray:
    xs = np.zeros((len(u_plan) + 1, model.nx))
    xs[0] = x0
    for k, u in enumerate(u_plan):
        xs[k + 1] = as_array(model.rk4(xs[k], net_torque(u, d_hat)))
    return xs


def plan_cost(design: Design, xs: np.ndarray, u_plan: np.ndarray, eta_d: np.ndarray,
              d_hat: np.ndarray | None = None) -> float:
    """delta sum_{k<N} (||x_k - x_e||_Q^2 + ||u_k + d_hat||_R^2) + ||x_N - x_e||_P^2, see (11)."""
    e = xs - equilibrium(eta_d, xs.shape[1])
    v = net_torque(u_plan, d_hat)
    stage = np.einsum("ki,ij,kj->", e[:-1], design.Q, e[:-1])
    stage += np.einsum("ki,ij,kj->", v, design.R, v)
    e_N = terminal_error(design, xs[-1], eta_d)
    return float(design.sample_time * stage + e_N @ design.P @ e_N)


def terminal_error(design: Design, x_N: np.ndarray, eta_d: np.ndarray) -> np.ndarray:
    """x_N - x_e in the terminal set's coordinates: D(eta_d) (x_N - x_e) with the lag."""
    e_N = x_N - equilibrium(eta_d, len(x_N))
    D = design.terminal_map(eta_d)
    return e_N if D is None else D @ e_N


def check_plan(model: Model, config: Config, design: Design, x0: np.ndarray,
               u_plan: np.ndarray, eta_d: np.ndarray, eps: float,
               d_hat: np.ndarray | None = None) -> PlanCheck:
    xs = rollout(model, x0, u_plan, d_hat)
    cons = config.constraints
    rates = np.array([as_array(model.body_rates(xk))[:2] for xk in xs[1:]])
    angle_ratio = float(np.max(np.abs(xs[1:, :2]))) / cons.angle_max
    rate_ratio = float(np.max(np.abs(rates))) / cons.rate_max
    input_ratio = float(np.max(np.abs(u_plan) / np.asarray(cons.torque_max)))
    e_N = terminal_error(design, xs[-1], eta_d)
    terminal_ratio = float(e_N @ design.S @ e_N) / eps**2 if eps > 0 else np.inf
    certified = (angle_ratio <= 1.0 and rate_ratio <= 1.0 and input_ratio <= 1.0
                 and terminal_ratio <= 1.0)
    return PlanCheck(certified, xs, angle_ratio, rate_ratio, input_ratio, terminal_ratio,
                     plan_cost(design, xs, u_plan, eta_d, d_hat))
