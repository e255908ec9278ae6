"""The SQP-RTI subproblem: linearize the RK4 model along a plan, condense, and lay out the
dense QP with the terminal ellipsoid kept exact.

Decision variable: z = [u_0; ...; u_{N-1}] / u_max (scaled torques, |z| <= 1).
Along the plan (x_bar, z_bar) rolled out from x_lin, the linearized states are
    x_k(z) = x_bar_k + G_k (z - z_bar) + E_k dx0,     dx0 = x - x_lin,
with G_0 = 0, G_{k+1} = A_k G_k + [0 .. B_k U .. 0] and E_0 = I, E_{k+1} = A_k E_k.

The QP (costs divided by delta, so that the stage weights keep their size):
    min 1/2 z'Hz + g'z   s.t.  lbA <= A z <= ubA  (phi, theta, omega_x, omega_y at k = 1..N,
                                                    each row scaled by its bound),
                               -1 <= z <= 1,
                               ||Lq z + cq||^2 <= 1  (terminal set (30), scaled by its radius),
where H = 2 [sum_{k=1}^{N-1} G_k'Q G_k + blkdiag(U R U) + G_N'P G_N / delta], the cost (11)
discretized as delta sum_k l(x_k, u_k) + V(x_N). The preparation (linearize, condense, H) needs
only the plan; the feedback (g, the bounds, the ellipsoid offset) needs x and eta_d.

When that QP has no solution (the OCP is infeasible after a large set-point jump,
docs/method.md §6 item 9), the constraints are relaxed in the order of their priority
(docs/method.md §8.10): first the terminal set alone (TERMINAL_SOFT: the same QP, the
ellipsoid's multiplier capped at rho_t, the state rows kept hard), and only if the state rows
themselves cannot be met, the state rows too (STATE_SOFT), by the exact (L1) penalty of the
state rows and the terminal set:
    min 1/2 z'Hz + g'z + 1/2 sigma s^2 + rho_s s + rho_t max(0, ||Lq z + cq||^2 - 1)
    s.t. lbA - w s <= A z <= ubA + w s (each row split into its two sides), -1 <= z <= 1,
         s >= 0,
with one slack s for all state rows (in units of their bounds), weighted in the rows of
stage k by w_k = decay^(k-1) (rti.state_slack_decay, 1 by default: below 1 the violation
allowed shrinks along the horizon), and the terminal violation priced through the ellipsoid
multiplier capped at rho_t (c_runtime/qp/qcqp.h). A feasible
problem never gets here: it is solved hard first.

With a [disturbance] table (offset-free prediction), the model sees the net torque u + d_hat
with the estimate d_hat held over the horizon, and the stage cost weighs u + d_hat (the torque
relative to the equilibrium torque u_e = -d_hat): the gradient gains 2 U R d_hat per stage.
The linearization keeps the d_hat it was made with (d_lin); the feedback's d_hat differs from
it by dd, which enters x_k like a torque held over every stage: its first-order effect is the
shift of z_bar by U^-1 dd in the affine parts c_k. Without the table d_hat is None and none of
this is computed.

This module is the specification of the generated C (templates/rti/*): same order of steps.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import Design
from attitude_nmpc.reference import qp
from attitude_nmpc.reference.fallback_law import EMERGENCY_SHARE
from attitude_nmpc.problem.model import NU, Model, as_array, equilibrium

# Relative acceptance band of the terminal ellipsoid in the subproblem (c_runtime/qp/qcqp.h):
# h carries a rounding noise of about cond(H) times the machine epsilon: in float (cond(H) ~
# 1e5 here) a band of 1e-4 left the search INEXACT on ~28 % of attitude-like problems, 1e-3
# on ~1 %.
QCQP_TOLERANCE = {"double": 1e-6, "float": 1e-3}

# Quadratic weight of the slack in the soft subproblem: it keeps the QP strictly convex
# (c_runtime/qp/qp.h needs H > 0) and is small against the linear price rho_s of the slack.
SLACK_HESSIAN = 1e-2

# A relaxed QP stopped by the step's budget leaves its working set to the next sample (the
# RTI continuation of docs/method.md §8.11), unless a multiplier exceeds this: the dual
# active-set method was then on its way along the unbounded dual ray of an infeasible QP, and
# the last sound working set is kept instead. (A search that ended INFEASIBLE is never
# continued.) On `jumps` with 12 iterations per step the budget stops' largest multipliers
# are at most 4.4e6; the infeasible ends' reach 3e17.
KEPT_MULTIPLIER_MAX = 1e12

# The subproblem's relaxation level, in the order the feedback tries them.
HARD = 0  # every constraint exact
TERMINAL_SOFT = 1  # the terminal set priced by rho_t, the state rows exact
STATE_SOFT = 2  # the state rows too, by one slack priced by rho_s (soft_qcqp)

# Rows per stage k = 1..N, in this order.
ROWS_PER_STAGE = 4  # phi, theta, omega_x, omega_y


@dataclass(frozen=True)
class SubproblemData:
    """Constants of the subproblem for one configuration."""

    N: int
    u_max: np.ndarray  # (3,)
    Q: np.ndarray
    R: np.ndarray
    P_over_delta: np.ndarray
    S_factor_T: np.ndarray  # F^T with S = F F^T (lower Cholesky factor F)
    angle_max: float
    rate_max: float
    state_backoff: float  # the subproblem's state rows are +-(1 - state_backoff)
    terminal_backoff: float  # the subproblem's terminal set is eps^2 (1 - terminal_backoff)
    state_penalty: float  # rho_s of the soft subproblem
    terminal_penalty: float  # rho_t of the soft subproblem (the cap of the multiplier)
    state_slack_weights: np.ndarray  # (N,): the slack's weight in the rows of stage k = 1..N
    nx: int = 6  # the prediction state's size (9 with the lag)
    # with the lag: eta_d -> D(eta_d), the terminal set and weight are in D (x_N - x_e)
    # (Design.terminal_map); None without it
    terminal_map: object = None
    # with the lag, in python-rti: the C's kernels (controllers/lag_qp.py LagKernels), whose
    # linearize and feedback_qp form the QP as the C does; None: the literal sums below
    lag_kernels: object = None
    # with the lag: the roll and pitch rows of stage N keep the stopping point through the
    # lag within the limits (stop_row): the time constants T (s) and the braking A (rad/s^2,
    # the fallback law's emergency braking); None without it
    stop_lag: tuple[float, float] | None = None
    stop_braking: tuple[float, float] | None = None
    # with the lag: the QP's change of variables z = T w (problem/lag_basis.py LagBasis,
    # set by lag_basis.for_controller); None without it
    basis: object = None

    @staticmethod
    def from_design(config: Config, design: Design) -> "SubproblemData":
        S_factor = np.linalg.cholesky(design.S)
        return SubproblemData(
            N=config.controller.horizon_steps,
            u_max=np.array(config.constraints.torque_max, dtype=float),
            Q=design.Q, R=design.R, P_over_delta=design.P / config.controller.sample_time,
            S_factor_T=S_factor.T, angle_max=config.constraints.angle_max,
            rate_max=config.constraints.rate_max, state_backoff=config.rti.state_backoff,
            terminal_backoff=config.rti.terminal_backoff,
            state_penalty=config.rti.state_penalty,
            terminal_penalty=config.rti.terminal_penalty,
            state_slack_weights=state_slack_weights(config.rti.state_slack_decay,
                                                    config.controller.horizon_steps),
            nx=design.S.shape[0],
            terminal_map=None if design.lag is None else design.terminal_map,
            **({} if design.lag is None else stop_constants(config)))

    @property
    def nz(self) -> int:
        return NU * self.N

    @property
    def nrows(self) -> int:
        return ROWS_PER_STAGE * self.N


@dataclass
class Linearization:
    """The preparation phase's result: the plan and its sensitivities."""

    x_lin: np.ndarray  # (6,) initial state of the rollout
    z_bar: np.ndarray  # (3N,) scaled plan
    x_bar: np.ndarray  # (N+1, 6) nonlinear rollout of the plan from x_lin
    G: np.ndarray  # (N+1, 6, 3N) d x_k / d z
    E: np.ndarray  # (N+1, 6, 6) d x_k / d x_0
    omega_bar: np.ndarray  # (N+1, 2) [omega_x, omega_y] along x_bar
    omega_jac: np.ndarray  # (N+1, 2, 6) their Jacobians
    H: np.ndarray  # (3N, 3N) QP Hessian
    d_lin: np.ndarray | None = None  # the disturbance estimate of the rollout (None: no table)
    # with the lag: D(eta_d) of the set point linearized for; the QP's terminal rows, weight
    # and gradient use it (None: D = I)
    D: np.ndarray | None = None
    # with the lag's change of variables (data.basis): the Hessian in w, T'HT formed in w
    H_w: np.ndarray | None = None


@dataclass
class QcqpData:
    """The feedback phase's QP: min 1/2 z'Hz + g'z, bounds, rows, and the ellipsoid."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray  # (4N, 3N)
    lbA: np.ndarray
    ubA: np.ndarray
    lb: np.ndarray  # (3N,) = -1
    ub: np.ndarray  # (3N,) = +1
    Lq: np.ndarray  # (6, 3N)
    cq: np.ndarray  # (6,)
    # with the lag's change of variables z = T w (lag_basis.py): T, H_w = T'HT and Lq T,
    # each formed in w; None without it
    T: np.ndarray | None = None
    H_w: np.ndarray | None = None
    Lq_w: np.ndarray | None = None


def state_slack_weights(decay: float, N: int) -> np.ndarray:
    """The slack's weight in the state rows of stage k = 1..N: decay^(k-1) (the generated C
    has these numbers as its STATE_SLACK_WEIGHTS)."""
    return np.array([decay ** k for k in range(N)])


def net_torque(u: np.ndarray, d_hat: np.ndarray | None) -> np.ndarray:
    """The torque the prediction model sees: u + d_hat, or u without a [disturbance] table."""
    return u if d_hat is None else u + d_hat


def linearize(model: Model, data: SubproblemData, x_lin: np.ndarray,
              u_plan: np.ndarray, d_hat: np.ndarray | None = None,
              eta_d: np.ndarray | None = None) -> Linearization:
    """Roll the plan (N x 3 torques) out from x_lin and condense (preparation phase). With
    the lag, the terminal weight is that of the set point eta_d (D(eta_d)' P D(eta_d)); with
    data.lag_kernels, formed as the C forms it (controllers/lag_qp.py)."""
    if data.lag_kernels is not None:
        return data.lag_kernels.linearize(model, data, x_lin, u_plan, d_hat, eta_d)
    N, nz, NX = data.N, data.nz, data.nx
    U = np.diag(data.u_max)
    x_bar = np.zeros((N + 1, NX))
    G = np.zeros((N + 1, NX, nz))
    E = np.zeros((N + 1, NX, NX))
    omega_bar = np.zeros((N + 1, 2))
    omega_jac = np.zeros((N + 1, 2, NX))
    x_bar[0] = x_lin
    E[0] = np.eye(NX)
    for k in range(N):
        x_next, A_k, B_k = model.rk4_jacobians(x_bar[k], net_torque(u_plan[k], d_hat))
        A_k, B_k = as_array(A_k), as_array(B_k)
        x_bar[k + 1] = as_array(x_next)
        G[k + 1] = A_k @ G[k]
        G[k + 1][:, NU * k:NU * (k + 1)] = B_k @ U
        E[k + 1] = A_k @ E[k]
    for k in range(1, N + 1):
        w, dw = model.rate_constraint(x_bar[k])
        omega_bar[k], omega_jac[k] = as_array(w), as_array(dw).reshape(2, NX)

    H = np.zeros((nz, nz))
    for k in range(1, N):
        H += G[k].T @ data.Q @ G[k]
    D = None if data.terminal_map is None else data.terminal_map(eta_d)
    G_N = G[N] if D is None else D @ G[N]
    H += G_N.T @ data.P_over_delta @ G_N
    URU = U @ data.R @ U
    for k in range(N):
        H[NU * k:NU * (k + 1), NU * k:NU * (k + 1)] += URU
    H = 2.0 * H
    H_w = None
    if data.basis is not None:  # sum_k (G_k T)'Q (G_k T) + (G_N T)'(P/delta)(G_N T) + T'RT
        T = data.basis.T
        H_w = data.basis.input_hessian + 2.0 * (
            sum((G[k] @ T).T @ data.Q @ (G[k] @ T) for k in range(1, N))
            + (G_N @ T).T @ data.P_over_delta @ (G_N @ T))
    z_bar = (u_plan / data.u_max).reshape(-1)
    return Linearization(x_lin=np.array(x_lin, dtype=float), z_bar=z_bar, x_bar=x_bar, G=G,
                         E=E, omega_bar=omega_bar, omega_jac=omega_jac, H=H,
                         d_lin=None if d_hat is None else np.array(d_hat, dtype=float), D=D,
                         H_w=H_w)


def stop_constants(config: Config) -> dict:
    """With the lag: SubproblemData's stop_lag and stop_braking (roll and pitch)."""
    T = np.broadcast_to(np.asarray(config.actuator.time_constant, dtype=float), 3)
    braking = [EMERGENCY_SHARE * u / j for u, j in
               zip(config.constraints.torque_max[:2], config.vehicle.inertia[:2])]
    return {"stop_lag": (float(T[0]), float(T[1])),
            "stop_braking": (float(braking[0]), float(braking[1]))}


def stop_lead(data: SubproblemData, v_bar: float, i: int) -> float:
    """s: the weight of the Euler rate in the stop row of axis i, T + |v_bar| / A."""
    return data.stop_lag[i] + abs(v_bar) / data.stop_braking[i]


def stop_row(data: SubproblemData, G_N: np.ndarray, c_N: np.ndarray, v_bar: float,
             i: int) -> tuple[np.ndarray, float]:
    """With the lag, the angle row of axis i (roll, pitch) at stage N: the stopping point
    p + T v + v |v| / (2 A) within the limits instead of the angle p (docs/method.md §12.6).
    Braking at A through the lag T takes at most v T + v^2 / (2 A) to stop (the lag acts
    like a delay of at most T), which the 50 ms horizon does not see: without the row the
    relaxed plans of `jumps` approached the angle limit at 3 rad/s, 7 deg before it, where
    no torque can stop the vehicle in time. Linearized along the plan's v_bar, like the rate
    rows: row (G_N[i] + lead G_N[3+i]) z, offset c_N[i] + lead c_N[3+i] - v_bar |v_bar| /
    (2 A), lead = stop_lead. Returns the row and the offset, both over angle_max."""
    lead = stop_lead(data, v_bar, i)
    row = (G_N[i] + lead * G_N[3 + i]) / data.angle_max
    offset = (c_N[i] + lead * c_N[3 + i]
              - v_bar * abs(v_bar) / (2.0 * data.stop_braking[i])) / data.angle_max
    return row, offset


def feedback_qp(data: SubproblemData, lin: Linearization, x: np.ndarray, eta_d: np.ndarray,
                eps: float, d_hat: np.ndarray | None = None) -> QcqpData:
    """The QP for the measured state x and set point eta_d (feedback phase)."""
    N, nz = data.N, data.nz
    x_e = equilibrium(eta_d, data.nx)
    if data.lag_kernels is not None:
        return data.lag_kernels.feedback_qp(data, lin, x, x_e, eps, d_hat)
    dx0 = np.asarray(x, dtype=float) - lin.x_lin
    z_bar = lin.z_bar
    if d_hat is not None:  # the estimate moved since the linearization: shift z_bar
        z_bar = z_bar - np.tile((d_hat - lin.d_lin) / data.u_max, N)
    # Affine parts c_k of x_k(z) = c_k + G_k z.
    c = np.array([lin.x_bar[k] - lin.G[k] @ z_bar + lin.E[k] @ dx0 for k in range(N + 1)])

    g = np.zeros(nz)
    for k in range(1, N):
        g += lin.G[k].T @ (data.Q @ (c[k] - x_e))
    # The terminal state in the coordinates of the terminal set (D (x_N - x_e) with the lag).
    G_N, e_N = (lin.G[N], c[N] - x_e) if lin.D is None else (lin.D @ lin.G[N],
                                                              lin.D @ (c[N] - x_e))
    g += G_N.T @ (data.P_over_delta @ e_N)
    g = 2.0 * g
    if d_hat is not None:  # (U z_k + d_hat)' R (U z_k + d_hat): 2 U R d_hat per stage
        g += np.tile(2.0 * data.u_max * (data.R @ d_hat), N)

    tight = 1.0 - data.state_backoff
    A = np.zeros((data.nrows, nz))
    lbA = np.zeros(data.nrows)
    ubA = np.zeros(data.nrows)
    for k in range(1, N + 1):
        r = ROWS_PER_STAGE * (k - 1)
        # Angles, linear in x: rows phi, theta scaled by angle_max (at stage N with the
        # lag: their stopping points, stop_row).
        for i in range(2):
            if k == N and data.stop_lag is not None:
                A[r + i], offset = stop_row(data, lin.G[k], c[k], lin.x_bar[k][3 + i], i)
            else:
                A[r + i] = lin.G[k][i] / data.angle_max
                offset = c[k][i] / data.angle_max
            lbA[r + i], ubA[r + i] = -tight - offset, tight - offset
        # Rates omega_x, omega_y, linearized about x_bar_k, scaled by rate_max.
        for i in range(2):
            row = lin.omega_jac[k][i]
            A[r + 2 + i] = row @ lin.G[k] / data.rate_max
            offset = (lin.omega_bar[k][i] + row @ (c[k] - lin.x_bar[k])) / data.rate_max
            lbA[r + 2 + i], ubA[r + 2 + i] = -tight - offset, tight - offset

    radius = eps * np.sqrt(1.0 - data.terminal_backoff)
    Lq = data.S_factor_T @ G_N / radius
    cq = data.S_factor_T @ e_N / radius
    basis = data.basis
    return QcqpData(H=lin.H, g=g, A=A, lbA=lbA, ubA=ubA, lb=-np.ones(nz), ub=np.ones(nz),
                    Lq=Lq, cq=cq, T=None if basis is None else basis.T, H_w=lin.H_w,
                    Lq_w=None if basis is None else data.S_factor_T @ G_N @ basis.T / radius)


def soft_working_set(data: SubproblemData, active: qp.WorkingSet) -> qp.WorkingSet:
    """A working set of the hard QP in the numbering of soft_qcqp, then the slack's bound
    s >= 0: row i on its upper side is soft row 2i, on its lower side 2i + 1, the bound on
    z_j stays the bound on z_j. The warm start of STATE_SOFT from the relaxed search that
    failed: with s = 0 those constraints are the hard ones, so the exact-penalty QP starts
    where that search stopped instead of from its unconstrained minimizer, where the
    slack's negative optimum violates every row (docs/method.md §8.10)."""
    m, constraints = data.nrows, []
    for c, side in zip(active.constraints, active.sides):
        if c < m:
            constraints.append(2 * c if side == qp.UPPER else 2 * c + 1)
        else:  # the bound on z_j, j = c - m
            constraints.append(2 * m + (c - m))
    constraints.append(2 * m + data.nz)  # s >= 0
    return qp.WorkingSet(tuple(constraints), tuple(active.sides) + (qp.LOWER,))


def soft_qcqp(data: SubproblemData, sub: QcqpData) -> QcqpData:
    """The exact-penalty subproblem in [z; s]: row i of sub, of stage k, becomes rows 2i (its
    upper side, A_i z - w_k s <= ubA_i) and 2i + 1 (its lower side, A_i z + w_k s >= lbA_i),
    with w_k = data.state_slack_weights[k - 1]. With weights below 1 the violation allowed
    shrinks along the horizon: the plan brings the state back within the limits instead of
    spending the violation it cannot avoid at stage 1 on every later stage."""
    nz, m = data.nz, data.nrows
    H = np.zeros((nz + 1, nz + 1))
    H[:nz, :nz] = sub.H
    H[nz, nz] = SLACK_HESSIAN
    weight = np.repeat(data.state_slack_weights, ROWS_PER_STAGE)
    A = np.zeros((2 * m, nz + 1))
    A[0::2, :nz] = sub.A
    A[0::2, nz] = -weight
    A[1::2, :nz] = sub.A
    A[1::2, nz] = weight
    lbA = np.full(2 * m, -np.inf)
    ubA = np.full(2 * m, np.inf)
    ubA[0::2] = sub.ubA
    lbA[1::2] = sub.lbA
    with_slack = lambda M, corner: np.block([[M, np.zeros((nz, 1))],
                                             [np.zeros((1, nz)), np.full((1, 1), corner)]])
    no_slack = lambda L: np.hstack([L, np.zeros((L.shape[0], 1))])
    changed = sub.T is not None  # the change of variables leaves the slack as it is
    return QcqpData(
        H=H, g=np.append(sub.g, data.state_penalty), A=A, lbA=lbA, ubA=ubA,
        lb=np.append(sub.lb, 0.0), ub=np.append(sub.ub, np.inf),
        Lq=no_slack(sub.Lq), cq=sub.cq,
        T=with_slack(sub.T, 1.0) if changed else None,
        H_w=with_slack(sub.H_w, SLACK_HESSIAN) if changed else None,
        Lq_w=no_slack(sub.Lq_w) if changed else None)
