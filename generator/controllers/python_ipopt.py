"""python-ipopt: the paper's method. Every sample, the OCP (11)-(12) (ocp.py) is solved to
convergence by CasADi's nlpsol with Ipopt, warm-started from the shifted previous solution.

One sample:
1. eps from (33). The initial guess is the previous plan shifted by one sample with the
   saturated u_CTC(x_N) appended (Ocp.shifted), or, without a previous plan, the rollout of the
   saturated CTC law from the measured state. The multipliers of the previous converged solve
   are shifted the same way and passed with Ipopt's warm start (measured on the `paper`
   scenario: 3.9 Ipopt iterations per step on average instead of 9.6 with the primal guess
   alone, and the same closed loop).
2. The solve is certified (status 0) when Ipopt converged (Solve_Succeeded or
   Solved_To_Acceptable_Level) and the nonlinear rollout of the clipped inputs from the
   measured state satisfies (12b)-(12c) within ocp.CERTIFY_TOL (1e-6 of each bound, of the
   terminal radius for (12c)). That tolerance absorbs Ipopt's bound relaxation
   (docs/method.md §6 item 9); see ocp.py for why 1e-6.
3. Otherwise (infeasible OCP after a set-point jump, iteration limit, ...): the previous plan
   shifted (FALLBACK_SHIFTED) while the set point is the one it was planned for, else the
   saturated CTC law (FALLBACK_LAW). Were eps <= 0 (no terminal set; a set point on or
   beyond the angle limit is refused before), the OCP would not be solved and the same
   ladder would apply.
The inputs the generated C controllers refuse are refused here too (InputRefused, with the
same status, input_status): x or eta_d not finite, |phi_d| or |theta_d| not below
angle_max (no terminal set), an Euler rate not below ABSURD_RATE_FACTOR rate_max.
With `input_delay_steps = 1` the torque computed now takes effect one sample later, as in
python-rti and the C controllers: the OCP starts from the state one sample ahead, predicted
from the measured x with the torque in flight (model.rk4; zero before the first command).
The applied torque is clipped to |u| <= torque_max. StepResult.solve_us is the wall time of
the whole step (guess, solve, check, fallback); details hold the Ipopt iterations, its return
status, the time of the nlpsol call alone, and the cost (11) of the applied plan on its
nonlinear rollout from the state it was planned from (the measured one, or the one predicted
over the delay).
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from attitude_nmpc import statuses
from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import design as run_design
from attitude_nmpc.problem.model import NX, build_model
from attitude_nmpc.problem.ipopt_options import CONVERGED, NOT_SOLVED, ipopt_options
from attitude_nmpc.problem.ocp import Ocp, Plan, build_ocp
from attitude_nmpc.controllers.base import InputRefused, StepResult
from attitude_nmpc.controllers.heading import toward_heading

def shift_multipliers(ocp: Ocp, lam_g: np.ndarray, lam_x: np.ndarray):
    """Multipliers moved one stage earlier, like the plan; the last stage keeps its own."""
    stage_g = (ocp.n_g - 1) // ocp.N  # per stage: dynamics (6), omega_x, omega_y
    stage_w = ocp.n_w // ocp.N  # per stage: u_k (3), x_{k+1} (6)
    g, x = lam_g.copy(), lam_x.copy()
    g[:ocp.n_g - 1 - stage_g] = lam_g[stage_g:ocp.n_g - 1]
    x[:ocp.n_w - stage_w] = lam_x[stage_w:]
    return g, x


class PythonIpoptController:
    name = "python-ipopt"

    def __init__(self, config: Config):
        self.config = config
        self.design = run_design(config)
        self.model = build_model(config, self.design)
        self.ocp = build_ocp(config, self.design, self.model)
        options = {"ipopt." + key: value for key, value in ipopt_options(config).items()}
        options.update({"print_time": False, "expand": True})
        self.solver = ca.nlpsol("python_ipopt", "ipopt", self.ocp.nlp, options)
        self.torque_max = np.array(config.constraints.torque_max, dtype=float)
        self.lag_factor = (None if config.actuator is None else config.actuator.sample_factor(
            config.controller.sample_time))
        self.reset()

    def reset(self) -> None:
        self._plan: Plan | None = None  # the plan applied last sample
        self._plan_eta_d: np.ndarray | None = None  # the set point it was made for
        self._multipliers = None  # (lam_g, lam_x) of the previous sample's converged solve
        # With an [actuator] table: the applied torque's estimate, carried forward from the
        # commands through the exact lag like python-rti's (the OCP's x0 is [x, tau_hat]).
        self.applied_torque = None if self.config.actuator is None else np.zeros(3)
        # With input_delay_steps = 1: the torque in flight, commanded last sample.
        self.in_flight = np.zeros(3)

    @property
    def plan(self) -> Plan | None:
        """The plan applied at the last sample (None after reset or a CTC fallback)."""
        return self._plan

    def step(self, x, eta_d) -> StepResult:
        start = time.perf_counter()
        x, eta_d = _vector(x, NX, "x"), _vector(eta_d, 3, "eta_d")
        refused = input_status(self.config, x, eta_d)
        if refused:
            raise InputRefused(f"python-ipopt refused its input: "
                               f"{statuses.status_message(refused)} (status {refused})")
        eta_d = toward_heading(eta_d, x)  # the short way (generator/controllers/heading.py)
        estimate = None
        if self.applied_torque is not None:
            estimate = self.applied_torque.copy()
            x = np.concatenate([x, estimate])
        delayed = bool(self.config.controller.input_delay_steps)
        in_flight = self.in_flight.copy()
        if delayed:
            x = np.array(self.model.rk4(x, in_flight), dtype=float).ravel()
        ocp = self.ocp
        eps = self.design.eps(eta_d)
        if self._plan is not None:
            guess = ocp.shifted(self._plan, eta_d)
        else:
            guess = ocp.ctc_rollout(x, eta_d)
        details = {"ipopt_iterations": 0, "ipopt_status": NOT_SOLVED,
                   "ipopt_us": 0.0}

        certified_u = None
        if eps > 0:
            args = dict(x0=ocp.pack(guess), p=ocp.parameters(x, eta_d, eps),
                        lbx=ocp.lbw, ubx=ocp.ubw, lbg=ocp.lbg, ubg=ocp.ubg)
            if self._multipliers is not None:
                args["lam_g0"], args["lam_x0"] = shift_multipliers(ocp, *self._multipliers)
            solve_start = time.perf_counter()
            solution = self.solver(**args)
            details["ipopt_us"] = 1e6 * (time.perf_counter() - solve_start)
            stats = self.solver.stats()
            details["ipopt_iterations"] = int(stats["iter_count"])
            details["ipopt_status"] = str(stats["return_status"])
            u_plan = np.clip(ocp.unpack(np.array(solution["x"]).ravel(), x).u,
                             -self.torque_max, self.torque_max)
            if (details["ipopt_status"] in CONVERGED
                    and ocp.is_certified(x, eta_d, eps, u_plan)):
                certified_u = u_plan
                self._multipliers = (np.array(solution["lam_g"]).ravel(),
                                     np.array(solution["lam_x"]).ravel())
        if certified_u is None:
            self._multipliers = None

        if certified_u is not None:
            status = statuses.CERTIFIED
            self._plan = ocp.rollout_plan(x, certified_u)
            applied = certified_u
        elif self._plan is not None and np.array_equal(self._plan_eta_d, eta_d):
            status = statuses.FALLBACK_SHIFTED
            self._plan = guess
            applied = guess.u
        else:
            status = statuses.FALLBACK_LAW
            self._plan = None
            applied = ocp.ctc_rollout(x, eta_d).u
        self._plan_eta_d = eta_d if self._plan is not None else None
        u = np.clip(applied[0], -self.torque_max, self.torque_max)
        details["cost"] = ocp.cost(x, eta_d, applied)
        if estimate is not None:
            details["applied_torque"] = estimate
            # The exact lag over the coming sample, with the torque that acts over it.
            acted = in_flight if delayed else u
            self.applied_torque = self.lag_factor * estimate + (1.0 - self.lag_factor) * acted
        self.in_flight = u
        return StepResult(u=u, status=status, eps=eps,
                          solve_us=1e6 * (time.perf_counter() - start), solves=int(eps > 0),
                          details=details)


def _vector(a, n, name) -> np.ndarray:
    a = np.asarray(a, dtype=float).ravel()
    if a.shape != (n,):
        raise ValueError(f"{name} must be {n} numbers, got {a!r}")
    return a.copy()


_INPUT_ERROR = {s.c_name: s.code for s in statuses.INPUT_ERRORS}


def input_status(config: Config, x: np.ndarray, eta_d: np.ndarray) -> int:
    """0, or the status with which the generated C controllers refuse this x and eta_d
    (their input checks, in their order)."""
    if not np.all(np.isfinite(x)):
        return _INPUT_ERROR["NON_FINITE_STATE"]
    if not np.all(np.isfinite(eta_d)):
        return _INPUT_ERROR["NON_FINITE_SETPOINT"]
    angle_max = config.constraints.angle_max
    if not (abs(eta_d[0]) < angle_max and abs(eta_d[1]) < angle_max):
        return _INPUT_ERROR["SETPOINT_OUT_OF_RANGE"]
    if not np.all(np.abs(x[3:]) < statuses.ABSURD_RATE_FACTOR * config.constraints.rate_max):
        return _INPUT_ERROR["ABSURD_RATE"]
    return 0


def make(config: Config) -> PythonIpoptController:
    return PythonIpoptController(config)
