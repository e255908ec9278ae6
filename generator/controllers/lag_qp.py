"""The lag's subproblem (an [actuator] table) formed as the generated C forms it: the same
kernels (stage_functions.condensing_kernels, evaluated by CasADi), called in the order of
c_runtime/rti/condensing.c and feedback_qp.c, with the same loops where the C has its own.

Why: the lag's QP is stiff (docs/method.md §12.4; its Hessians' condition numbers 4e6 up to
4e7). The literal sums of subproblem.py and the C's recursions agree to a few 1e-16 of the
QP's data, and a backward-stable solve passes that on as cond x eps: 7e-10 u_max between
python-rti and the C. Formed by the same operations on the same numbers, the data are the
same bits, and so are the solver's iterates (reference/qp.py mirrors qp.c in the same way).
Without the lag, subproblem.py's sums stay the specification (the nominal controller is
pinned by tests/unit/test_nominal_unchanged.py).

What subproblem.py forms literally, this forms by the recursions of condensing.c (the
comment at its top): block column j by block column, V = G_{k,j}: the stage's rows and
S_factor_T D G_N; the Hessian in the applied torques H_w stage by stage from the blocks of
d x_k / d w (condense_in_basis), and the one in z from it, H = T^-T H_w T^-1
(hessian_in_commands: for the diagnostics only, verify's condition bound and the tests; the
solvers read H_w, and the C does not form H, c_runtime/qp/qp.h); and in the feedback, the
affine parts
d_{k+1} = A_k d_k - Bu_k w_k, the gradient rho_N = D'(P/delta) D e_N, rho_k = Q t_k + A_k'
rho_{k+1}, g_k = 2 Bu_k' rho_{k+1}. tests/unit/test_lag_qp.py checks that these are the literal
sums to rounding. python-rti sets SubproblemData.lag_kernels to a LagKernels, and
subproblem.linearize and feedback_qp hand the lag's subproblem to it.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from attitude_nmpc.codegen import stage_functions
from attitude_nmpc.problem.model import NU, Model
from attitude_nmpc.problem.subproblem import (ROWS_PER_STAGE, Linearization, QcqpData,
                                              SubproblemData, net_torque)


def _flat(value) -> np.ndarray:
    """A CasADi DM output as a numpy array of its shape (a vector flat)."""
    a = np.array(value, dtype=float)
    return a.ravel() if a.ndim == 2 and 1 in a.shape else a


@dataclass(frozen=True)
class LagKernels:
    """The C's model functions for one controller (built once: CasADi, about a second)."""

    rk4_jacobians: ca.Function  # (x, u) -> (x_next, A, Bu, omega_xy, Omega)
    rate_constraint: ca.Function  # x -> (omega_xy, Omega)
    terminal_map: ca.Function  # eta_d -> M
    kernels: dict  # stage_functions.condensing_kernels
    input_hessian: np.ndarray  # 2 U R U, the C's QP_INPUT_HESSIAN
    tightening: float  # 1 - state_backoff, the C's STATE_TIGHTENING
    radius_factor: float  # sqrt(1 - terminal_backoff), the C's TERMINAL_RADIUS_FACTOR

    @staticmethod
    def build(model: Model, data: SubproblemData, inertia) -> "LagKernels":
        U = np.diag(data.u_max)
        return LagKernels(
            rk4_jacobians=stage_functions.rk4_jacobians(model, data.u_max),
            rate_constraint=model.rate_constraint,
            terminal_map=stage_functions.terminal_map_function(inertia),
            kernels=stage_functions.condensing_kernels(model, data),
            input_hessian=2.0 * U @ data.R @ U,
            tightening=1.0 - data.state_backoff,
            radius_factor=float(np.sqrt(1.0 - data.terminal_backoff)))

    def call(self, name: str, *args) -> list[np.ndarray]:
        out = self.kernels[name](*args)
        return [_flat(v) for v in (out if isinstance(out, (list, tuple)) else [out])]

    # subproblem.linearize and feedback_qp call these when SubproblemData.lag_kernels is set
    def linearize(self, model, data, x_lin, u_plan, d_hat, eta_d) -> "LagLinearization":
        return linearize(self, model, data, x_lin, u_plan, d_hat, eta_d)

    def feedback_qp(self, data, lin, x, x_e, eps, d_hat) -> QcqpData:
        return feedback_qp(self, data, lin, x, x_e, eps, d_hat)


@dataclass
class LagLinearization(Linearization):
    """Linearization with what the C keeps of it: the stages' A_k and Bu_k, the terminal
    set's S_factor_T D G_N (the C's Lq before the feedback scales it) and the hard QP's rows."""

    A: list | None = None
    Bu: list | None = None
    TV: np.ndarray | None = None  # (nx, 3N)
    rows: np.ndarray | None = None  # (4N, 3N)
    M: np.ndarray | None = None  # the torque block of D (3 x 3)
    TV_w: np.ndarray | None = None  # S_factor_T D G^w_N (the C's Lq_w before the feedback)


def linearize(kernels: LagKernels, model: Model, data: SubproblemData, x_lin: np.ndarray,
              u_plan: np.ndarray, d_hat: np.ndarray | None,
              eta_d: np.ndarray) -> LagLinearization:
    """rti_linearize with the plan kept (ctc_from = N): roll out, linearize, condense."""
    N, nz, NX = data.N, data.nz, data.nx
    x_bar = np.zeros((N + 1, NX))
    omega_bar = np.zeros((N + 1, 2))
    omega_jac = np.zeros((N + 1, 2, NX))
    A, Bu = [], []
    x_bar[0] = x_lin
    M = _flat(kernels.terminal_map(eta_d))
    for k in range(N):
        x_next, A_k, B_k, w, dw = (_flat(v) for v in kernels.rk4_jacobians(
            x_bar[k], net_torque(u_plan[k], d_hat)))
        x_bar[k + 1], omega_bar[k], omega_jac[k] = x_next, w, dw.reshape(2, NX)
        A.append(A_k)
        Bu.append(B_k)
    w, dw = kernels.rate_constraint(x_bar[N])
    omega_bar[N], omega_jac[N] = _flat(w), _flat(dw).reshape(2, NX)

    lead = np.array([_stop_lead(data, x_bar[N], i) for i in range(2)])  # condensing.c terminal

    # condense(): block column by block column, the rows and S_factor_T D G_N; the Hessian
    # in the applied torques (condense_in_basis), and from it the one in z.
    rows = np.zeros((ROWS_PER_STAGE * N, nz))
    TV = np.zeros((NX, nz))
    for j in range(N):
        V = Bu[j]
        columns = slice(NU * j, NU * (j + 1))
        for k in range(j + 1, N):
            out = kernels.call("advance", A[k], V, omega_jac[k])
            V = out[0]
            rows[ROWS_PER_STAGE * (k - 1):ROWS_PER_STAGE * k, columns] = np.vstack(out[1:])
        out = kernels.call("terminal", V, omega_jac[N], M, lead)
        TV[:, columns] = np.vstack(out[:NX])
        rows[ROWS_PER_STAGE * (N - 1):, columns] = np.vstack(out[NX:])
    H_w, TV_w = condense_in_basis(kernels, data, A, Bu, M)
    H = hessian_in_commands(H_w, data.basis)
    z_bar = (u_plan / data.u_max).reshape(-1)
    return LagLinearization(
        x_lin=np.array(x_lin, dtype=float), z_bar=z_bar, x_bar=x_bar, G=None, E=None,
        omega_bar=omega_bar, omega_jac=omega_jac, H=H,
        d_lin=None if d_hat is None else np.array(d_hat, dtype=float),
        D=None, A=A, Bu=Bu, TV=TV, rows=rows, M=M, H_w=H_w, TV_w=TV_w)


def condense_in_basis(kernels: LagKernels, data: SubproblemData, A: list, Bu: list,
                      M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """condensing.c condense_in_basis: H_w = T'HT and S_factor_T D G^w_N from the columns
    G^w_{k,m} (block m of d x_k / d w), stage by stage (stage_functions._basis_kernels)."""
    N, nz, NX = data.N, data.nz, data.nx
    basis = data.basis
    H_w = np.tril(basis.input_hessian)
    TV_w = np.zeros((NX, nz))
    V = [None] * N
    block = lambda i, m: (slice(NU * i, NU * (i + 1)), slice(NU * m, NU * (m + 1)))

    def add(i, m, H_block):
        rows, columns = block(i, m)
        H_w[rows, columns] = H_w[rows, columns] + (np.tril(H_block) if i == m else H_block)

    for k in range(1, N + 1):
        for m in range(k):
            if m == k - 1:
                V[m] = kernels.call("basis_start", Bu[m], basis.diagonal[NU * m:NU * (m + 1)])[0]
            elif m == k - 2:
                V[m] = kernels.call("basis_second", A[k - 1], V[m], Bu[k - 1],
                                    basis.subdiagonal[NU * m:NU * (m + 1)])[0]
            else:
                V[m] = kernels.call("propagate", A[k - 1], V[m])[0]
        if k < N:
            for i in range(k):
                for m in range(i + 1):
                    add(i, m, kernels.call("stage_gram", V[i], V[m])[0])
    Lambda = kernels.call("terminal_weight", M)[0]
    for m in range(N):
        WV = kernels.call("weigh", Lambda, V[m])[0]
        for i in range(m, N):
            add(i, m, kernels.call("terminal_gram", V[i], WV)[0])
        TV_w[:, NU * m:NU * (m + 1)] = np.vstack(kernels.call("terminal_factor", V[m], M))
    return np.tril(H_w) + np.tril(H_w, -1).T, TV_w


def hessian_in_commands(H_w: np.ndarray, basis) -> np.ndarray:
    """H = T^-T H_w T^-1 (the C's former condensing.c hessian_in_commands; for the diagnostics,
    the solvers read H_w) by back substitutions with T's two
    diagonals, X = H_w T^-1 (x_m = (h_m - T_{m+3,m} x_{m+3}) / T_mm, m descending), then
    H = T^-T X (the same on X's columns, rows m >= c): each entry as the C forms it (the
    loops over the other index are vectorized: elementwise, the same operations)."""
    nz = H_w.shape[0]
    diagonal, subdiagonal = basis.diagonal, basis.subdiagonal
    X = np.zeros((nz, nz))
    for m in range(nz - 1, -1, -1):
        s = H_w[:, m]
        if m + NU < nz:
            s = s - subdiagonal[m] * X[:, m + NU]
        X[:, m] = s / diagonal[m]
    H = X
    for m in range(nz - 1, -1, -1):
        s = H[m, :m + 1]
        if m + NU < nz:
            s = s - subdiagonal[m] * H[m + NU, :m + 1]
        H[m, :m + 1] = s / diagonal[m]
    return np.tril(H) + np.tril(H, -1).T  # the QP reads the lower triangle


def _stop_lead(data: SubproblemData, x_bar_N: np.ndarray, i: int) -> float:
    """rti.h stop_lead: T + |v_bar| / A of roll (i = 0) or pitch (1), as subproblem.stop_lead."""
    return data.stop_lag[i] + abs(x_bar_N[3 + i]) / data.stop_braking[i]


def _in_order(x: np.ndarray, y: np.ndarray) -> float:
    """x'y as the C's loop sums it: one running sum from 0, in index order."""
    s = 0.0
    for a, b in zip(x, y):
        s += a * b
    return s


def feedback_qp(kernels: LagKernels, data: SubproblemData, lin: LagLinearization,
                x: np.ndarray, x_e: np.ndarray, eps: float,
                d_hat: np.ndarray | None) -> QcqpData:
    """rti_feedback_qp: the gradient, the rows' bounds and the ellipsoid for x."""
    N, nz, NX = data.N, data.nz, data.nx
    z_shift = np.zeros(NU) if d_hat is None else (d_hat - lin.d_lin) / data.u_max
    c = np.zeros((N + 1, NX))
    d = np.asarray(x, dtype=float) - lin.x_lin
    for k in range(N + 1):
        c[k] = lin.x_bar[k] + d
        if k == N:
            break
        d = kernels.call("affine_step", lin.A[k], lin.Bu[k], d,
                         lin.z_bar[NU * k:NU * (k + 1)] - z_shift)[0]
    e = c[N] - x_e
    rho = kernels.call("terminal_gradient", e, lin.M)[0]
    e = e.copy()
    e[NX - NU:] = [_in_order(lin.M[i], e[NX - NU:]) for i in range(NU)]  # terminal_coordinates
    g = np.zeros(nz)
    for k in range(N - 1, -1, -1):
        g[NU * k:NU * (k + 1)] = kernels.call("input_gradient", lin.Bu[k], rho)[0]
        if k == 0:
            break
        rho = kernels.call("gradient_step", lin.A[k], rho, c[k] - x_e)[0]
    if d_hat is not None:  # + 2 U R d_hat on every stage
        for j in range(NU):
            s = 2.0 * data.u_max[j] * _in_order(data.R[j], d_hat)
            g[j::NU] += s

    tight = kernels.tightening
    lbA, ubA = np.zeros(data.nrows), np.zeros(data.nrows)
    for k in range(1, N + 1):
        r = ROWS_PER_STAGE * (k - 1)
        for i in range(2):
            offset = c[k][i] / data.angle_max
            if k == N:  # the stopping point through the lag (subproblem.stop_row)
                v = lin.x_bar[N][3 + i]
                offset = (c[N][i] + _stop_lead(data, lin.x_bar[N], i) * c[N][3 + i]
                          - v * abs(v) / (2.0 * data.stop_braking[i])) / data.angle_max
            lbA[r + i], ubA[r + i] = -tight - offset, tight - offset
        for i in range(2):
            v = _in_order(lin.omega_jac[k][i], c[k] - lin.x_bar[k])
            offset = (lin.omega_bar[k][i] + v) / data.rate_max
            lbA[r + 2 + i], ubA[r + 2 + i] = -tight - offset, tight - offset

    radius = eps * kernels.radius_factor
    Lq = lin.TV / radius
    cq = np.array([_in_order(data.S_factor_T[i], e) / radius for i in range(NX)])
    return QcqpData(H=lin.H, g=g, A=lin.rows, lbA=lbA, ubA=ubA, lb=-np.ones(nz),
                    ub=np.ones(nz), Lq=Lq, cq=cq, T=data.basis.T, H_w=lin.H_w,
                    Lq_w=lin.TV_w / radius)
