"""The optimal control problem (11)-(12) as one NLP, built once with CasADi.

Shared by the python-ipopt reference controller, the generated Ipopt C backend and the tests.
It is discretized as what really runs on the vehicle: N = horizon_steps samples of length
delta, the torque held over each sample, one RK4 step (`model.rk4`) per sample.

    min  delta * sum_{k=0}^{N-1} (|x_k - x_e|_Q^2 + |u_k|_R^2) + |x_N - x_e|_P^2        (11)
    s.t. x_{k+1} = rk4(x_k, u_k),  x_0 = measured state                              (12a)
         |phi_k|, |theta_k| <= angle_max, |omega_x,k|, |omega_y,k| <= rate_max,
         k = 1..N, with omega = W(eta) eta_dot;  |u_k| <= torque_max, k = 0..N-1       (12b)
         (x_N - x_e)' S (x_N - x_e) <= eps^2, eps from (33)                           (12c, 30)

Multiple shooting: the decision vector w holds, for k = 0..N-1, the scaled input
v_k = u_k / torque_max followed by the scaled state z_{k+1} = x_{k+1} / state_scale, where
state_scale is angle_max for the angles and rate_max for their derivatives. So every bound of
(12b) on a decision variable is +-1, and Ipopt sees variables of order one instead of torques
of ~1e-3 N m. The constraint vector g holds, per stage, the dynamics residual (scaled like
the state) and omega_x, omega_y of x_{k+1} divided by rate_max, then the terminal constraint
as (x_N - x_e)' S (x_N - x_e) / eps^2 <= 1 (measured in units of the terminal set's size,
so its conditioning does not depend on how small eps is). The objective is the cost divided
by `cost_scale` (see COST_SCALE_NOTE below). All bounds are constants; the parameters are
p = [x0 (6), eta_d (3), eps (1)], so one Ipopt problem serves every step.

Besides the NLP, the module builds the plan helpers as CasADi Functions, so that Python and
the generated C share one definition: the nonlinear rollout of a plan's inputs, its cost,
its constraint margins (the certification check), the shift used for warm starts and for the
shifted fallback, and the saturated CTC rollout used as a cold start.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import Design
from attitude_nmpc.problem.model import NX, NU, Model, W_inverse

NP = NX + 3 + 1  # parameters: x0, eta_d, eps

# Relative tolerance of the certification check: a plan is certified when its nonlinear
# rollout satisfies every bound of (12b) and the terminal radius of (12c) to within this
# fraction of the bound. Ipopt's converged iterates sit inside bounds relaxed by
# bound_relax_factor = 1e-8 (absolute, on the constraint as Ipopt sees it) and satisfy the
# dynamics to tol. Errata 9 measured overshoots of ~6e-6 relative for an unscaled
# formulation: 1e-8 N m of relaxation on a 1.7e-3 N m bound. In this scaled formulation
# the bounds are O(1), and the largest overshoot measured over the `paper` and `steps`
# scenarios (2200 converged solves) is 4e-9 of a bound. 1e-6 certifies every converged
# solution with a wide margin and still rejects a plan that really leaves the set.
CERTIFY_TOL = 1e-6

# COST_SCALE_NOTE: Ipopt's dual infeasibility test (tol) is absolute, and the cost of a
# typical plan is ~1e-5..1e-2 (angle errors of ~1e-2 rad, Q = 1, delta = 0.01, P ~ 1.5).
# The objective is therefore divided by the terminal cost of an error of angle_max on one angle,
# |angle_max e_1|_P^2 (0.011 for the paper's vehicle), which makes plans near the bounds cost
# O(1). Measured on 400 steps of the `paper` scenario against solves at tol = 1e-12: at
# tol = 1e-8 the first input u_0 / u_max is within 6e-7 on 99 % of the steps (median 6e-9;
# up to 3e-5 on the 4 steps where the terminal constraint is active with a multiplier of
# ~1e-10, a degenerate optimum), against 1.4e-4 (median 6e-7) without this scaling.


@dataclass(frozen=True)
class Plan:
    """An input sequence with its predicted states, in SI units."""

    u: np.ndarray  # (N, 3) torques, N m; u[k] is held over sample k
    x: np.ndarray  # (N + 1, 6) states; x[0] is the state the plan starts from


@dataclass(frozen=True)
class Ocp:
    """The NLP of (11)-(12) and the plan helpers, for one configuration."""

    N: int
    n_w: int  # decision variables, 9 N
    n_g: int  # constraints, 8 N + 1
    nlp: dict  # {'x': w, 'p': p, 'f': f, 'g': g} (MX), for casadi.nlpsol
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    u_scale: np.ndarray  # torque_max (3)
    x_scale: np.ndarray  # state_scale (6)
    cost_scale: float  # NLP objective = cost / cost_scale
    # CasADi Functions (see build_ocp for their signatures):
    pack_plan: ca.Function
    unpack_plan: ca.Function
    rollout: ca.Function
    plan_cost: ca.Function
    plan_margins: ca.Function
    shift: ca.Function
    ctc_plan: ca.Function
    terminal_radius: ca.Function
    nx: int = NX  # the state's size: 9 with the lag ([eta, eta_dot, tau])

    @property
    def stage_size(self) -> int:
        """Entries of w per stage: v_k (3) and z_{k+1} (nx)."""
        return NU + self.nx

    # --- decision vector layout -------------------------------------------------------
    def u_index(self, k: int) -> slice:
        """Slice of w holding v_k = u_k / torque_max."""
        return slice(self.stage_size * k, self.stage_size * k + NU)

    def x_index(self, k: int) -> slice:
        """Slice of w holding z_k = x_k / state_scale, k = 1..N."""
        if not 1 <= k <= self.N:
            raise IndexError(f"state x_{k} is not a decision variable (k = 1..{self.N})")
        return slice(self.stage_size * (k - 1) + NU, self.stage_size * k)

    def pack(self, plan: Plan) -> np.ndarray:
        """The scaled decision vector w of a plan (its x[0] is not part of w)."""
        u, x = _plan_arrays(plan, self.N, self.nx)
        return np.array(self.pack_plan(u.ravel(), x.ravel())).ravel()

    def unpack(self, w, x0) -> Plan:
        """The plan (SI units) of a decision vector, starting from x0."""
        w = np.asarray(w, dtype=float).ravel()
        if w.shape != (self.n_w,):
            raise ValueError(f"decision vector has {w.size} entries, expected {self.n_w}")
        u, x = self.unpack_plan(w, _vector(x0, self.nx, "x0"))
        return Plan(np.array(u).reshape(self.N, NU), np.array(x).reshape(self.N + 1, self.nx))

    def parameters(self, x0, eta_d, eps) -> np.ndarray:
        """p = [x0, eta_d, eps]."""
        return np.concatenate([_vector(x0, self.nx, "x0"), _vector(eta_d, 3, "eta_d"),
                               [float(eps)]])

    # --- plan helpers (numpy wrappers of the CasADi Functions) ------------------------
    def rollout_plan(self, x0, u) -> Plan:
        """The plan made of inputs u (N, 3) and their nonlinear rollout from x0."""
        u = np.asarray(u, dtype=float).reshape(self.N, NU)
        x = np.array(self.rollout(_vector(x0, self.nx, "x0"), u.ravel())).reshape(self.N + 1, self.nx)
        return Plan(u, x)

    def cost(self, x0, eta_d, u) -> float:
        """Cost (11) of inputs u (N, 3) on their nonlinear rollout from x0."""
        u = np.asarray(u, dtype=float).reshape(self.N, NU)
        return float(self.plan_cost(_vector(x0, self.nx, "x0"), _vector(eta_d, 3, "eta_d"),
                                    u.ravel()))

    def margins(self, x0, eta_d, eps, u) -> np.ndarray:
        """Relative constraint margins of inputs u on their rollout from x0; <= 0 is feasible.

        Order: |phi_k|/angle_max - 1, |theta_k|/angle_max - 1 (k = 1..N), then
        |omega_x,k|/rate_max - 1, |omega_y,k|/rate_max - 1 (k = 1..N), then
        |u_k,i|/torque_max_i - 1 (k = 0..N-1, i = 0..2), then sqrt(e' S e)/eps - 1.
        """
        u = np.asarray(u, dtype=float).reshape(self.N, NU)
        return np.array(self.plan_margins(_vector(x0, self.nx, "x0"), _vector(eta_d, 3, "eta_d"),
                                          float(eps), u.ravel())).ravel()

    def is_certified(self, x0, eta_d, eps, u, tol: float = CERTIFY_TOL) -> bool:
        """Whether the rollout of u from x0 satisfies (12b)-(12c) within tol (relative)."""
        return bool(np.max(self.margins(x0, eta_d, eps, u)) <= tol)

    def shifted(self, plan: Plan, eta_d) -> Plan:
        """The plan one sample later: drop u_0 and x_0, append the saturated u_CTC(x_N) and
        its RK4 step. Feasible by the paper's construction when x_N is in the terminal set."""
        u, x = _plan_arrays(plan, self.N, self.nx)
        u1, x1 = self.shift(u.ravel(), x.ravel(), _vector(eta_d, 3, "eta_d"))
        return Plan(np.array(u1).reshape(self.N, NU), np.array(x1).reshape(self.N + 1, self.nx))

    def ctc_rollout(self, x0, eta_d) -> Plan:
        """The plan of the saturated CTC law applied at every sample from x0 (a cold start)."""
        u, x = self.ctc_plan(_vector(x0, self.nx, "x0"), _vector(eta_d, 3, "eta_d"))
        return Plan(np.array(u).reshape(self.N, NU), np.array(x).reshape(self.N + 1, self.nx))


def _vector(a, n, name) -> np.ndarray:
    a = np.asarray(a, dtype=float).ravel()
    if a.shape != (n,):
        raise ValueError(f"{name} has {a.size} entries, expected {n}")
    return a


def _plan_arrays(plan: Plan, N: int, nx: int = NX):
    u = np.asarray(plan.u, dtype=float)
    x = np.asarray(plan.x, dtype=float)
    if u.shape != (N, NU) or x.shape != (N + 1, nx):
        raise ValueError(f"plan has u {u.shape} and x {x.shape}, expected ({N}, {NU}) and "
                         f"({N + 1}, {nx})")
    return u, x


def _omega_xy(model: Model, x):
    return model.body_rates(x)[:2]


class DisturbanceUnsupported(ValueError):
    """The Ipopt backend has no disturbance observer: it refuses a [disturbance] table."""


def check_no_disturbance(config: Config) -> None:
    """Refuse a [disturbance] table (DisturbanceUnsupported): this NLP predicts with u alone,
    so an Ipopt controller of it would ignore d_hat and lose the offset-free property and the
    certificates computed on torque_max - disturbance.torque_max (docs/method.md §11)."""
    if config.disturbance is not None:
        raise DisturbanceUnsupported(
            f"{config.name}: the ipopt backend (python-ipopt, c-ipopt) carries no disturbance "
            "observer; a [disturbance] table needs the rti backend (python-rti, c-rti)")


@dataclass(frozen=True)
class _Costs:
    """The cost (11) and the terminal set's form (12c) of a configuration, on CasADi
    expressions."""

    config: Config
    design: Design

    def stage(self, x, u, x_e):
        e = x - x_e
        d = self.design
        return self.config.controller.sample_time * (ca.bilin(ca.DM(d.Q), e, e)
                                                     + ca.bilin(ca.DM(d.R), u, u))

    def terminal_error(self, x, x_e):
        """x - x_e in the terminal set's coordinates: D(eta_d) (x - x_e) with the lag
        (Design.terminal_map; eta_d = x_e[:3])."""
        e = x - x_e
        if self.design.lag is None:
            return e
        J = ca.DM(list(self.config.vehicle.inertia))
        torque = J * ca.mtimes(W_inverse(x_e[:3]), e[6:] / J)
        return ca.vertcat(e[:6], torque)

    def terminal(self, x, x_e):
        e = self.terminal_error(x, x_e)
        return ca.bilin(ca.DM(self.design.P), e, e)

    def terminal_form(self, x, x_e):
        e = self.terminal_error(x, x_e)
        return ca.bilin(ca.DM(self.design.S), e, e)


def _state_scale(config: Config, nx: int) -> np.ndarray:
    """The scale of the state in w: angle_max, rate_max and, with the lag (nx = 9), the
    torque scaled by torque_max."""
    cons = config.constraints
    return np.array([cons.angle_max] * 3 + [cons.rate_max] * 3
                    + ([] if nx == 6 else list(cons.torque_max)))


def _nlp(config: Config, model: Model, costs: _Costs, x_scale: np.ndarray,
         cost_scale: float) -> dict:
    """The NLP {'x': w, 'p': p, 'f': f, 'g': g}. One stage, an SX function mapped over the
    horizon: its cost term and its constraint rows [dynamics residual (nx), omega_x, omega_y
    of x_{k+1} (2)]. The map keeps the horizon out of the expression graph: derivatives and
    generated C are those of one stage, looped N times."""
    N, NX = config.controller.horizon_steps, model.nx
    rate_max = config.constraints.rate_max
    u_max = np.array(config.constraints.torque_max, dtype=float)
    xk, xk1, x_ek = (ca.SX.sym(n, NX) for n in ("x_k", "x_next", "x_e"))
    uk = ca.SX.sym("u_k", NU)
    stage = ca.Function(
        "ocp_stage", [xk, uk, xk1, x_ek],
        [costs.stage(xk, uk, x_ek),
         ca.vertcat((model.rk4(xk, uk) - xk1) / ca.DM(x_scale), _omega_xy(model, xk1) / rate_max)],
        ["x_k", "u_k", "x_next", "x_e"], ["cost", "g"])

    n_stage = NU + NX
    w = ca.MX.sym("w", n_stage * N)
    p = ca.MX.sym("p", NX + 4)
    x0, eta_d, eps = p[:NX], p[NX:NX + 3], p[NX + 3]
    x_e = ca.vertcat(eta_d, ca.DM.zeros(NX - 3))
    stages = ca.reshape(w, n_stage, N)  # column k: [v_k; z_{k+1}]
    U = stages[:NU, :] * ca.repmat(ca.DM(u_max), 1, N)
    X = stages[NU:, :] * ca.repmat(ca.DM(x_scale), 1, N)  # x_1 .. x_N
    X_prev = ca.horzcat(x0, X[:, :N - 1])  # x_0 .. x_{N-1}
    stage_costs, G = stage.map(N)(X_prev, U, X, ca.repmat(x_e, 1, N))
    x_N = X[:, N - 1]
    cost = ca.sum2(stage_costs) + costs.terminal(x_N, x_e)
    g = ca.vertcat(ca.vec(G), costs.terminal_form(x_N, x_e) / eps**2)
    return {"x": w, "p": p, "f": cost / cost_scale, "g": g}


def _nlp_bounds(N: int, NX: int) -> tuple[list, list, list, list]:
    """lbw, ubw, lbg, ubg. The applied torque (with the lag) is bounded like the command: a
    convex combination of commands within the box stays in it."""
    stage_lbw = [-1.0] * NU + [-1.0, -1.0] + [-np.inf] * 4 + [-1.0] * (NX - 6)
    stage_ubw = [1.0] * NU + [1.0, 1.0] + [np.inf] * 4 + [1.0] * (NX - 6)
    lbg = ([0.0] * NX + [-1.0, -1.0]) * N + [-np.inf]
    ubg = ([0.0] * NX + [1.0, 1.0]) * N + [1.0]
    return stage_lbw * N, stage_ubw * N, lbg, ubg


def _plan_layout(N: int, NX: int, u_max: np.ndarray,
                 x_scale: np.ndarray) -> tuple[ca.Function, ca.Function]:
    """pack_plan and unpack_plan, w <-> plan: w = [v_0, z_1, v_1, z_2, ..., v_{N-1}, z_N]
    (see Ocp.u_index, Ocp.x_index)."""
    us = ca.MX.sym("u", NU * N)
    xs = ca.MX.sym("x", NX * (N + 1))
    x0s = ca.MX.sym("x0", NX)
    u_maxs = ca.DM(u_max)
    u_columns = ca.reshape(us, NU, N)  # column k: u_k
    x_columns = ca.reshape(xs, NX, N + 1)  # column k: x_k
    pack_plan = ca.Function(
        "pack_plan", [us, xs],
        [ca.vec(ca.vertcat(u_columns / ca.repmat(u_maxs, 1, N),
                           x_columns[:, 1:] / ca.repmat(ca.DM(x_scale), 1, N)))],
        ["u", "x"], ["w"])
    ws = ca.MX.sym("w", (NU + NX) * N)
    w_columns = ca.reshape(ws, NU + NX, N)
    unpack_plan = ca.Function(
        "unpack_plan", [ws, x0s],
        [ca.vec(w_columns[:NU, :] * ca.repmat(u_maxs, 1, N)),
         ca.vertcat(x0s, ca.vec(w_columns[NU:, :] * ca.repmat(ca.DM(x_scale), 1, N)))],
        ["w", "x0"], ["u", "x"])
    return pack_plan, unpack_plan


def _plan_checks(config: Config, model: Model,
                 costs: _Costs) -> tuple[ca.Function, ca.Function, ca.Function]:
    """rollout, plan_cost and plan_margins of an input sequence on its nonlinear rollout."""
    N, NX = config.controller.horizon_steps, model.nx
    angle_max, rate_max = config.constraints.angle_max, config.constraints.rate_max
    x0s = ca.MX.sym("x0", NX)
    eta_ds = ca.MX.sym("eta_d", 3)
    eps_s = ca.MX.sym("eps")
    us = ca.MX.sym("u", NU * N)
    x_es = ca.vertcat(eta_ds, ca.DM.zeros(NX - 3))
    u_maxs = ca.DM(np.array(config.constraints.torque_max, dtype=float))
    states = [x0s]
    for k in range(N):
        states.append(model.rk4(states[-1], us[NU * k:NU * (k + 1)]))
    rollout = ca.Function("rollout", [x0s, us], [ca.vertcat(*states)], ["x0", "u"], ["x"])

    cost = sum(costs.stage(states[k], us[NU * k:NU * (k + 1)], x_es) for k in range(N))
    cost += costs.terminal(states[N], x_es)
    plan_cost = ca.Function("plan_cost", [x0s, eta_ds, us], [cost], ["x0", "eta_d", "u"],
                            ["cost"])

    angle_margins = [ca.fabs(states[k][:2]) / angle_max - 1 for k in range(1, N + 1)]
    rate_margins = [ca.fabs(_omega_xy(model, states[k])) / rate_max - 1
                    for k in range(1, N + 1)]
    torque_margins = [ca.fabs(us[NU * k:NU * (k + 1)]) / u_maxs - 1 for k in range(N)]
    terminal_margin = ca.sqrt(costs.terminal_form(states[N], x_es)) / eps_s - 1
    plan_margins = ca.Function(
        "plan_margins", [x0s, eta_ds, eps_s, us],
        [ca.vertcat(*angle_margins, *rate_margins, *torque_margins, terminal_margin)],
        ["x0", "eta_d", "eps", "u"], ["margins"])
    return rollout, plan_cost, plan_margins


def _ctc_functions(config: Config, model: Model) -> tuple[ca.Function, ca.Function]:
    """shift (the plan one sample later, the saturated u_CTC appended) and ctc_plan (the
    saturated CTC law rolled out: a cold start)."""
    N, NX = config.controller.horizon_steps, model.nx
    x0s = ca.MX.sym("x0", NX)
    eta_ds = ca.MX.sym("eta_d", 3)
    us = ca.MX.sym("u", NU * N)
    xs = ca.MX.sym("x", NX * (N + 1))
    u_maxs = ca.DM(np.array(config.constraints.torque_max, dtype=float))

    def saturate(u):
        return ca.fmin(ca.fmax(u, -u_maxs), u_maxs)

    x_last = xs[NX * N:]
    u_append = saturate(model.ctc(x_last, eta_ds))
    shift = ca.Function(
        "shift", [us, xs, eta_ds],
        [ca.vertcat(us[NU:], u_append), ca.vertcat(xs[NX:], model.rk4(x_last, u_append))],
        ["u", "x", "eta_d"], ["u_shifted", "x_shifted"])

    ctc_states, ctc_inputs = [x0s], []
    for k in range(N):
        ctc_inputs.append(saturate(model.ctc(ctc_states[-1], eta_ds)))
        ctc_states.append(model.rk4(ctc_states[-1], ctc_inputs[-1]))
    ctc_plan = ca.Function("ctc_plan", [x0s, eta_ds],
                           [ca.vertcat(*ctc_inputs), ca.vertcat(*ctc_states)],
                           ["x0", "eta_d"], ["u", "x"])
    return shift, ctc_plan


def _terminal_radius(config: Config, design: Design) -> ca.Function:
    """(33), the same formula as Design.eps, for the generated C."""
    angle_max = config.constraints.angle_max
    eta_ds = ca.MX.sym("eta_d", 3)
    eps_eta = ca.fmin(ca.fmin(design.eps_max,
                              angle_max - ca.fmax(ca.fabs(eta_ds[0]), ca.fabs(eta_ds[1]))),
                      design.eps_rate_bound)
    return ca.Function("terminal_radius", [eta_ds], [eps_eta], ["eta_d"], ["eps"])


def build_ocp(config: Config, design: Design, model: Model) -> Ocp:
    check_no_disturbance(config)
    N = config.controller.horizon_steps
    NX = model.nx  # 9 with the lag: the torque in the state, scaled by torque_max
    u_max = np.array(config.constraints.torque_max, dtype=float)
    x_scale = _state_scale(config, NX)
    e1 = np.zeros(NX)
    e1[0] = config.constraints.angle_max
    cost_scale = float(e1 @ design.P @ e1)  # COST_SCALE_NOTE
    costs = _Costs(config, design)
    lbw, ubw, lbg, ubg = _nlp_bounds(N, NX)
    pack_plan, unpack_plan = _plan_layout(N, NX, u_max, x_scale)
    rollout, plan_cost, plan_margins = _plan_checks(config, model, costs)
    shift, ctc_plan = _ctc_functions(config, model)
    return Ocp(N=N, n_w=(NU + NX) * N, n_g=(NX + 2) * N + 1,
               nlp=_nlp(config, model, costs, x_scale, cost_scale),
               lbw=np.array(lbw), ubw=np.array(ubw), lbg=np.array(lbg), ubg=np.array(ubg),
               u_scale=u_max, x_scale=x_scale, cost_scale=cost_scale,
               pack_plan=pack_plan, unpack_plan=unpack_plan, rollout=rollout,
               plan_cost=plan_cost, plan_margins=plan_margins, shift=shift,
               ctc_plan=ctc_plan, terminal_radius=_terminal_radius(config, design), nx=NX)
