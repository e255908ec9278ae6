"""Random test problems for the QP/QCQP solver (deterministic given the numpy Generator).

`random_qp`: a generic strictly convex QP. `attitude_qcqp`: a QCQP shaped like the SQP-RTI
subproblem of the paper's vehicle (n = 3N scaled torques, 4N state rows scaled by their
bounds, box |z| <= 1, a terminal ellipsoid ||Lq z + cq||^2 <= 1), built from a perturbed
double-integrator model of the three axes, condensed over the horizon.
"""
from __future__ import annotations

import numpy as np

from attitude_nmpc.reference.qp import QPProblem


def random_qp(rng: np.random.Generator, n: int, m: int, box: float = 1.0,
              condition: float = 1e2) -> QPProblem:
    """H = U diag(eigenvalues geometrically spread over [1, condition]) U' with U a random
    orthogonal matrix, g large enough that the unconstrained minimizer leaves the feasible
    set, rows of A in random directions with two-sided bounds around A z_c for a z_c inside
    the box (so the QP is feasible)."""
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    eigenvalues = np.geomspace(1.0, condition, n)
    H = (U * eigenvalues) @ U.T
    H = 0.5 * (H + H.T)
    g = rng.standard_normal(n) * condition * 0.5
    A = rng.standard_normal((m, n))
    z_c = rng.uniform(-0.5 * box, 0.5 * box, n)
    center = A @ z_c
    lbA = center - rng.uniform(0.05, 1.0, m)
    ubA = center + rng.uniform(0.05, 1.0, m)
    return QPProblem(H=H, g=g, A=A, lbA=lbA, ubA=ubA, lb=-box * np.ones(n), ub=box * np.ones(n))


def attitude_qcqp(rng: np.random.Generator, N: int = 5, ellipsoid_scale: float | None = None,
                  x0_shift: np.ndarray | None = None
                  ) -> tuple[QPProblem, np.ndarray, np.ndarray, float]:
    """A QCQP like the paper's subproblem: returns (problem, Lq, cq, r2 = 1).

    Model: per axis, angle and rate driven by the scaled torque z (u = u_max z), sampled at
    delta = 10 ms, with a random coupling of a few percent. States in units of their bounds
    (5 deg, 2 rad/s). Cost: sum_k x_k'Q x_k + z'Rz + x_N'P x_N / delta (as the subproblem
    divides by delta). The terminal radius is drawn around the unconstrained terminal value
    (ellipsoid_scale times it, default log-uniform in [0.3, 3]), so the ellipsoid is active
    about half of the time. x0_shift (6, scaled units) moves the initial state after the
    draws: the same generator state with a small shift gives the next step of a closed
    loop (for warm starts).
    """
    delta = 0.01
    angle_max, rate_max = np.deg2rad(5.0), 2.0
    b = np.array([43e-4, 43e-4, 17e-4]) / np.array([1.4e-5, 1.4e-5, 2.2e-5])  # u_max / J
    Ad = np.eye(6)
    Ad[:3, 3:] = delta * np.eye(3)
    Bd = np.vstack((0.5 * delta**2 * np.diag(b), delta * np.diag(b)))
    Ad = Ad + 0.02 * delta * rng.standard_normal((6, 6))
    Bd = Bd * (1.0 + 0.05 * rng.standard_normal((6, 3)))
    # scaled states: x = T s, s in units of the bounds
    T = np.diag([angle_max] * 3 + [rate_max] * 3)
    As, Bs = np.linalg.solve(T, Ad @ T), np.linalg.solve(T, Bd)
    Q = T @ np.diag([1.0, 1.0, 1.0, 0.1, 0.1, 0.1]) @ T
    R = 0.001 * np.eye(3)
    P = T @ np.kron(np.array([[1.456, 1.0], [1.0, 1.3125]]), np.eye(3)) @ T

    x0 = np.concatenate((rng.uniform(-1.0, 1.0, 3), rng.uniform(-1.0, 1.0, 3)))
    x_ref = np.concatenate((rng.uniform(-0.8, 0.8, 3), np.zeros(3)))
    if x0_shift is not None:
        x0 = x0 + x0_shift
    n = 3 * N
    Phi, Gamma = [], []
    Pk, Gk = np.eye(6), np.zeros((6, n))
    for k in range(N):
        Gk = As @ Gk
        Gk[:, 3 * k:3 * k + 3] += Bs
        Pk = As @ Pk
        Phi.append(Pk.copy())
        Gamma.append(Gk.copy())
    H = 2.0 * np.kron(np.eye(N), R)
    g = np.zeros(n)
    for k in range(N):
        W = P / delta if k == N - 1 else Q
        offset = Phi[k] @ x0 - x_ref
        H += 2.0 * Gamma[k].T @ W @ Gamma[k]
        g += 2.0 * Gamma[k].T @ W @ offset
    # one overall factor (the solution does not change) brings H to the entries of the
    # brief: max |H_ij| about 1e2, smallest eigenvalue about 1e-3
    H, g = 0.5 * (H + H.T) / 30.0, g / 30.0
    rows, lbA, ubA = [], [], []
    for k in range(N):
        for i in (0, 1, 3, 4):  # phi, theta, omega_x ~ dphi, omega_y ~ dtheta
            rows.append(Gamma[k][i])
            free = Phi[k][i] @ x0
            lbA.append(-1.0 - free)
            ubA.append(1.0 - free)
    A = np.array(rows)
    problem = QPProblem(H=H, g=g, A=A, lbA=np.array(lbA), ubA=np.array(ubA),
                        lb=-np.ones(n), ub=np.ones(n))

    K = np.hstack((-0.5 * np.eye(3), -0.8 * np.eye(3))) @ T  # gains on the scaled states
    S = np.eye(6) + K.T @ K
    Ls = np.linalg.cholesky(S).T
    terminal = Ls @ T  # x_N'S x_N in the scaled states
    Lq = terminal @ Gamma[N - 1]
    cq = terminal @ (Phi[N - 1] @ x0 - x_ref)
    z_free = np.linalg.solve(H, -g)
    value = float(np.sum((Lq @ z_free + cq) ** 2))
    scale = ellipsoid_scale if ellipsoid_scale is not None else float(
        np.exp(rng.uniform(np.log(0.3), np.log(3.0))))
    eps = np.sqrt(max(value, 1e-6) * scale)
    return problem, Lq / eps, cq / eps, 1.0


def random_qcqp(rng: np.random.Generator, n: int, m: int, p: int = 6,
                condition: float = 1e2) -> tuple[QPProblem, np.ndarray, np.ndarray, float]:
    """random_qp plus an ellipsoid ||Lq z + cq||^2 <= r2 (Lq: p x n) centered near the QP
    solution z_qp (Lq z = -cq at z_qp plus a small perturbation), with r2 drawn
    log-uniformly in [0.3, 3] times its value at z_qp: the ellipsoid is active about half of
    the time, and mostly feasible."""
    from attitude_nmpc.reference.qp import solve_qp

    problem = random_qp(rng, n, m, condition=condition)
    Lq = rng.standard_normal((p, n))
    z_qp = solve_qp(problem).z
    cq = -Lq @ (z_qp + 0.1 * rng.standard_normal(n))
    value = float(np.sum((Lq @ z_qp + cq) ** 2))
    r2 = value * float(np.exp(rng.uniform(np.log(0.3), np.log(3.0))))
    return problem, Lq, cq, r2


def kkt_residuals(problem: QPProblem, z: np.ndarray, y_rows: np.ndarray,
                  y_bounds: np.ndarray, extra_gradient: np.ndarray | None = None
                  ) -> dict[str, float]:
    """Scaled KKT residuals of a QP solution with multipliers in the solver's convention
    (H z + g = A' y_rows + y_bounds, y > 0 at an active lower side, y < 0 at an upper one).
    extra_gradient is added to H z + g (the QCQP's 2 lam Lq'(Lq z + cq)).

    stationarity: ||H z + g (+ extra) - A'y_rows - y_bounds||_inf / (||H|| ||z|| + ||g|| + 1)
    primal: largest bound violation, relative to 1 + |bound|
    dual: largest multiplier of the wrong sign (y > 0 where only the upper side can be
          active counts, as does y < 0 at a lower side), relative to 1 + ||y||_inf
    complementarity: largest |y_i| * distance of row i to the side its sign activates,
          relative to (1 + ||y||_inf)(1 + |bound|)
    """
    H, g, A = problem.H, problem.g, problem.A
    grad = H @ z + g
    if extra_gradient is not None:
        grad = grad + extra_gradient
    scale = np.linalg.norm(H, np.inf) * np.linalg.norm(z, np.inf) + np.linalg.norm(g, np.inf)
    stationarity = np.linalg.norm(grad - A.T @ y_rows - y_bounds, np.inf) / (scale + 1.0)
    values = np.concatenate((A @ z, z))
    lower = np.concatenate((problem.lbA, problem.lb))
    upper = np.concatenate((problem.ubA, problem.ub))
    y = np.concatenate((y_rows, y_bounds))
    y_scale = 1.0 + np.max(np.abs(y), initial=0.0)
    with np.errstate(invalid="ignore"):
        primal = np.max(np.concatenate((
            np.where(np.isfinite(lower), (lower - values) / (1.0 + np.abs(lower)), 0.0),
            np.where(np.isfinite(upper), (values - upper) / (1.0 + np.abs(upper)), 0.0),
            [0.0])))
        lower_gap = np.where(y > 0, (values - lower) / (1.0 + np.abs(lower)), 0.0)
        upper_gap = np.where(y < 0, (upper - values) / (1.0 + np.abs(upper)), 0.0)
    dual = np.max(np.concatenate((np.where(~np.isfinite(lower), np.maximum(y, 0.0), 0.0),
                                  np.where(~np.isfinite(upper), np.maximum(-y, 0.0), 0.0),
                                  [0.0]))) / y_scale
    complementarity = np.max(np.abs(y) * np.abs(lower_gap + upper_gap), initial=0.0) / y_scale
    return {"stationarity": float(stationarity), "primal": float(primal), "dual": float(dual),
            "complementarity": float(complementarity)}
