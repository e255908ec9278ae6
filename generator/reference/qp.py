"""Dense QP (Goldfarb-Idnani dual active set) and QCQP (one exact ellipsoid), numpy mirror
of the C runtime (c_runtime/qp/qp.c, c_runtime/qp/qcqp.c): same operations in the same order, same
tie-breaking, tolerances and limits, so that in double both give the same active sets,
iteration counts and statuses. See c_runtime/qp/qp.h and c_runtime/qp/qcqp.h for the maths.
The sums run in the C loops' order (the _dot, _matvec, ... kernels below), so that in double
the two agree to the last bits on most problems, far below the 1e-12 the lockstep needs.

    minimize 1/2 z'Hz + g'z  s.t.  lbA <= A z <= ubA,  lb <= z <= ub
    (QCQP: and ||Lq z + cq||^2 <= r2)

Constraint numbering: c in [0, m) is row c of A, m + i is the bound on z_i; sides LOWER (-1)
and UPPER (+1). Multipliers: H z + g = A' y_rows + y_bounds (y > 0 lower side active,
y < 0 upper side active).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

LOWER = -1
UPPER = 1

SOLVED = 0
MAX_ITERATIONS = 1
INFEASIBLE = 2
NOT_POSITIVE_DEFINITE = 3
INEXACT = 4  # QCQP only
PENALIZED = 5  # QCQP only: lam reached lam_max with h > 0 (the exact-penalty solution)
INVALID_INPUT = -1

INF = 1e20  # a bound with |value| >= INF is absent (so are +-inf)
MACHINE_EPS = float(np.finfo(float).eps)  # NMPC_RT_MACHINE_EPS of nmpc_rt.h
FEAS_TOL = 256.0 * MACHINE_EPS
DEP_TOL = 1024.0 * MACHINE_EPS
# _givens_norm: sqrt(a^2 + b^2) as written is exact to rounding from the square root of the
# smallest normal number up to the largest finite one (NMPC_RT_SMALLEST_NORMAL, _LARGEST).
GIVENS_SAFE_MIN = float(np.sqrt(np.finfo(float).tiny))
GIVENS_SAFE_MAX = float(np.finfo(float).max)
# Working-set changes by the residual model per multiplier step (solve_qcqp): constraints
# held (_hold) or released (_release) in the factorization instead of a new QP.
MODEL_CHANGES_PER_STEP = 4
ENTER, LEAVE = 0, 1  # the kinds of those changes (_ResidualModel.solution)
# The work of a QCQP search (solve_qcqp's max_work; c_runtime/qp/qcqp.h NMPC_RT_QCQP_WORK_*),
# in units of about 1,000 Cortex-M4F instructions: each part is charged before it runs, and
# runs only if the budget covers it. These constants are the charges fitted at n = 15, 16 and
# p = 6 (WORK_REFERENCE); work_charges scales them to other sizes.
WORK_QP = 16  # a QP's factorization: H = L_H L_H', z0 = -H^-1 g, J = L_H^-T
WORK_RESUME = 3  # a resumed QP's z0 = -J J' g (solve_qcqp's resume)
WORK_HESSIAN = 6  # H + 2 lam Lq'Lq, for a QP at lam > 0
WORK_WARM_START = 2  # per constraint of a QP's warm start
WORK_ITERATION = 6  # an active-set iteration (a warm start's drops included)
WORK_MODEL = 20  # a multiplier step's residual model: M, K, the prediction, its solution
WORK_CHANGE = 20  # a constraint held or released by the model, and its new prediction
WORK_REFERENCE = (16, 6)  # (n, p) the constants were fitted at


@dataclass(frozen=True)
class WorkCharges:
    """The charges of a search on a QP of n variables with a p-row ellipsoid (WORK_*)."""

    qp: int
    resume: int
    hessian: int
    warm_start: int
    iteration: int
    model: int
    change: int


# The operation counts of the parts, shapes in n and p measured on the Cortex-M4F at n = 15,
# 30 and 60 (docs/method.md §8.11); only their ratios to the reference's are used (qcqp.c
# operation_count).
_WORK_COUNTS = {
    "qp": (WORK_QP, lambda n, p: 30 * n * n + n ** 3),
    "resume": (WORK_RESUME, lambda n, p: n * n),
    "hessian": (WORK_HESSIAN, lambda n, p: 6 * p * n * n + n ** 3),
    "warm_start": (WORK_WARM_START, lambda n, p: 50 * n + 3 * n * n),
    "iteration": (WORK_ITERATION, lambda n, p: 25 * n + 3 * n * n),
    "model": (WORK_MODEL, lambda n, p: p * (8 + n)),
    "change": (WORK_CHANGE, lambda n, p: n * n + p * n),
}


def work_charges(n: int, p: int) -> WorkCharges:
    """Each part's charge at n variables and p ellipsoid rows (qcqp_work_charges): the fitted
    constant scaled by the ratio of the part's operation count to the reference's, rounded
    up, never below the constant."""
    n0, p0 = WORK_REFERENCE
    if n <= n0 and p <= p0:
        return WorkCharges(*(charge for charge, _ in _WORK_COUNTS.values()))
    return WorkCharges(**{part: max(charge, -(-charge * count(n, p) // count(n0, p0)))
                          for part, (charge, count) in _WORK_COUNTS.items()})


UNLIMITED_WORK = 1 << 30  # max_work of a search without a work budget
PD_TOL = 16.0 * MACHINE_EPS


@dataclass(frozen=True)
class QPProblem:
    H: np.ndarray    # (n, n) symmetric positive definite (lower triangle read)
    g: np.ndarray    # (n,)
    A: np.ndarray    # (m, n)
    lbA: np.ndarray  # (m,)
    ubA: np.ndarray  # (m,)
    lb: np.ndarray   # (n,)
    ub: np.ndarray   # (n,)
    # A change of variables z = T w (qp.h): T (n, n; lower triangular, its strict upper
    # triangle is not read) and H_w = T'HT, formed in w by the caller; the solver factors
    # H_w (in reversed order, H_w = U_w U_w') and works with J = T U_w^-T. None: none.
    T: np.ndarray | None = None
    H_w: np.ndarray | None = None


@dataclass(frozen=True)
class WorkingSet:
    """Ordered working set: constraints[k] is active on sides[k]."""

    constraints: tuple[int, ...] = ()
    sides: tuple[int, ...] = ()


@dataclass
class QPResult:
    z: np.ndarray
    status: int
    active: WorkingSet
    y_rows: np.ndarray
    y_bounds: np.ndarray
    iterations: int


@dataclass
class QCQPResult:
    z: np.ndarray
    status: int
    lam: float
    h: float  # ||Lq z + cq||^2 - r2
    multiplier_steps: int
    iterations: int  # summed over all QPs
    qp: QPResult = field(repr=False)
    work: int = 0  # the work units charged (WORK_*)
    # Stopped by a QP's iteration limit: solve_qcqp(resume=this) continues that QP (C: the
    # factors stay in the workspace, qcqp_resume); factor is that QP's factorization.
    resumable: bool = False
    factor: object = field(default=None, repr=False, compare=False)




class QPInputError(ValueError):
    """Bad dimensions or a bad warm start (the C code returns INVALID_INPUT)."""


# -- kernels that sum in the order of c_runtime/qp/linalg.c (products are exact elementwise) ----
def _dot(x: np.ndarray, y: np.ndarray) -> float:
    """x'y as nmpc_rt_dot: the even and the odd indices summed separately (each in index
    order), then added."""
    p = x * y
    even = np.add.accumulate(p[0::2])[-1] if p.shape[0] > 0 else 0.0
    odd = np.add.accumulate(p[1::2])[-1] if p.shape[0] > 1 else 0.0
    return float(even + odd)


def _dot_in_order(x: np.ndarray, y: np.ndarray) -> float:
    """x'y as one running sum in index order (the explicit loops of the C code)."""
    return float(np.add.accumulate(x * y)[-1]) if x.shape[0] > 0 else 0.0


def _matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x, each row as _dot (matvec)."""
    m, n = A.shape
    P = A * x
    even = np.add.accumulate(P[:, 0::2], axis=1)[:, -1] if n > 0 else np.zeros(m)
    odd = np.add.accumulate(P[:, 1::2], axis=1)[:, -1] if n > 1 else np.zeros(m)
    return even + odd


def _matvec_transposed(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A'x accumulated row by row, y += x_i A_i (matvec_transposed)."""
    if A.shape[0] == 0:
        return np.zeros(A.shape[1])
    return np.add.accumulate(A * x[:, None], axis=0)[-1]


def _abs_sums(A: np.ndarray) -> np.ndarray:
    """sum_j |A_ij| per row, with the partial sums of _dot (abs_sum in qp.c)."""
    m, n = A.shape
    B = np.abs(A)
    even = np.add.accumulate(B[:, 0::2], axis=1)[:, -1] if n > 0 else np.zeros(m)
    odd = np.add.accumulate(B[:, 1::2], axis=1)[:, -1] if n > 1 else np.zeros(m)
    return even + odd


def _cholesky(H: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor from the lower triangle of H, left-looking with _dot
    (cholesky); None when a pivot is not above PD_TOL times its diagonal entry."""
    n = H.shape[0]
    factor = np.tril(H).astype(float)
    for j in range(n):
        pivot = factor[j, j] - _dot(factor[j, :j], factor[j, :j])
        if not pivot > PD_TOL * factor[j, j]:
            return None
        diag = np.sqrt(pivot)
        factor[j, j] = diag
        if j + 1 < n:
            factor[j + 1:, j] = (factor[j + 1:, j]
                                 - _matvec(factor[j + 1:, :j], factor[j, :j])) / diag
    return factor


def _lower_inverse(L: np.ndarray) -> np.ndarray:
    """L^-1 column by column (lower_inverse): x_j = 1 / L_jj and
    x_i = -(sum_{k=j}^{i-1} L_ik x_k) / L_ii for i > j."""
    n = L.shape[0]
    X = np.zeros((n, n))
    for j in range(n):
        x = np.zeros(n)
        x[j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            x[i] = -_dot(L[i, j:i], x[j:i]) / L[i, i]
        X[j:, j] = x[j:]
    return X


def _cholesky_update(L: np.ndarray, x: np.ndarray) -> None:
    """L <- the lower Cholesky factor of L L' + x x', in place, by Givens rotations column by
    column (cholesky_update; x is overwritten)."""
    n = L.shape[0]
    for k in range(n):
        if x[k] == 0.0:
            continue
        r = _givens_norm(float(L[k, k]), float(x[k]))
        c = r / L[k, k]
        s = x[k] / L[k, k]
        c_inverse = L[k, k] / r
        L[k, k] = r
        for i in range(k + 1, n):
            L[i, k] = (L[i, k] + s * x[i]) * c_inverse
            x[i] = c * x[i] - s * L[i, k]


def _lower_solve(L: np.ndarray, x: np.ndarray) -> np.ndarray:
    """L^-1 x, forward substitution (lower_solve)."""
    x = x.copy()
    for i in range(x.shape[0]):
        x[i] = (x[i] - _dot(L[i, :i], x[:i])) / L[i, i]
    return x


def _lower_transposed_solve(L: np.ndarray, x: np.ndarray) -> np.ndarray:
    """L^-T x, back substitution (lower_transposed_solve)."""
    x = x.copy()
    for i in range(x.shape[0] - 1, -1, -1):
        x[i] = (x[i] - _dot_in_order(L[i + 1:, i], x[i + 1:])) / L[i, i]
    return x


def _givens_norm(a: float, b: float) -> float:
    """sqrt(a^2 + b^2) of a Givens rotation (b != 0), scaled by max(|a|, |b|) where the
    squares would underflow or overflow (c_runtime/qp/linalg.h nmpc_rt_givens_norm)."""
    h = np.sqrt(a * a + b * b)
    if GIVENS_SAFE_MIN <= h <= GIVENS_SAFE_MAX:
        return h
    m = max(abs(a), abs(b))
    am, bm = a / m, b / m
    return m * np.sqrt(am * am + bm * bm)


def _present(b: float) -> bool:
    return abs(b) < INF


class _Workspace:
    """The state of one Goldfarb-Idnani solve (mirror of NMPC_RT(qp_workspace)).

    Constraints n'z >= b: a lower side has n = a, b = lb; an upper side n = -a, b = -ub.
    H = L_H L_H' (L_H its Cholesky factor), J = L_H^-T Q with L_H^-1 N = Q [R; 0] for the
    active normals N; Jt = J'.
    H^-1 = J J'; for a new constraint p the primal step direction is J2 J2' n_p and the dual
    step direction is R^-1 J1' n_p.
    """

    def __init__(self, p: QPProblem):
        self.p = p
        self.n = p.H.shape[0]
        self.m = p.A.shape[0]
        n = self.n
        self.Jt = np.zeros((n, n))
        self.H_factor = np.zeros((n, n))  # L_H, the Cholesky factor of H
        self.inverted = False  # the C code has formed J (a constraint has entered)
        self.R = np.zeros((n, n))
        self.u = np.zeros(n)                # multipliers of the active set
        self.normal_norm = np.zeros(n)      # ||n_j||_{H^-1} of the active constraints
        self.active_constraint = [0] * n
        self.active_side = [0] * n
        self.is_active = [0] * (self.m + n)
        self.q = 0
        self.row_norm1 = _abs_sums(p.A) if self.m > 0 else np.zeros(0)

    # -- the constraints ---------------------------------------------------------------------
    def side_bound(self, c: int, side: int) -> float:
        p = self.p
        if c < self.m:
            return float(p.lbA[c] if side == LOWER else p.ubA[c])
        return float(p.lb[c - self.m] if side == LOWER else p.ub[c - self.m])

    def side_violation(self, c: int, side: int, z: np.ndarray) -> float:
        """b - n'z: lb - a'z (lower side) or a'z - ub (upper side)."""
        value = _dot(self.p.A[c], z) if c < self.m else float(z[c - self.m])
        bound = self.side_bound(c, side)
        return bound - value if side == LOWER else value - bound

    def transformed_normal(self, c: int, side: int) -> np.ndarray:
        """d = J' n for the normal n of constraint c on its side."""
        self.inverted = True
        d = _matvec(self.Jt, self.p.A[c]) if c < self.m else self.Jt[:, c - self.m].copy()
        return -d if side == UPPER else d

    # -- Goldfarb-Idnani updates of J and R --------------------------------------------------
    def add_constraint(self, d: np.ndarray, c: int, side: int, normal_norm: float,
                       multiplier: float, companion: np.ndarray | None = None) -> None:
        """Givens rotations from the bottom zero d[q+1:], applied to the rows of Jt; then
        column q of R is d[:q+1]. A companion (rows x n - q: column k - q a linear function of
        row k of Jt) is rotated with them."""
        q, Jt = self.q, self.Jt
        for k in range(self.n - 1, q, -1):
            if d[k] != 0.0:
                h = _givens_norm(d[k - 1], d[k])
                cs, sn = d[k - 1] / h, d[k] / h
                d[k - 1], d[k] = h, 0.0
                x, y = Jt[k - 1].copy(), Jt[k].copy()
                Jt[k - 1] = cs * x + sn * y
                Jt[k] = cs * y - sn * x
                if companion is not None:
                    x, y = companion[:, k - 1 - q].copy(), companion[:, k - q].copy()
                    companion[:, k - 1 - q] = cs * x + sn * y
                    companion[:, k - q] = cs * y - sn * x
        self.R[:q + 1, q] = d[:q + 1]
        self.active_constraint[q] = c
        self.active_side[q] = side
        self.normal_norm[q] = normal_norm
        self.u[q] = multiplier
        self.is_active[c] = side
        self.q = q + 1

    def drop_constraint(self, l: int) -> None:
        """Remove column l of R; Givens rotations on rows j, j+1 (of R and Jt) restore the
        triangular form of the Hessenberg remainder."""
        q, R, Jt = self.q, self.R, self.Jt
        self.is_active[self.active_constraint[l]] = 0
        for j in range(l, q - 1):
            R[:j + 2, j] = R[:j + 2, j + 1]
            self.active_constraint[j] = self.active_constraint[j + 1]
            self.active_side[j] = self.active_side[j + 1]
            self.normal_norm[j] = self.normal_norm[j + 1]
            self.u[j] = self.u[j + 1]
        for j in range(l, q - 1):
            a, b = R[j, j], R[j + 1, j]
            if b != 0.0:
                h = _givens_norm(a, b)
                cs, sn = a / h, b / h
                R[j, j], R[j + 1, j] = h, 0.0
                x, y = R[j, j + 1:q - 1].copy(), R[j + 1, j + 1:q - 1].copy()
                R[j, j + 1:q - 1] = cs * x + sn * y
                R[j + 1, j + 1:q - 1] = cs * y - sn * x
                x, y = Jt[j].copy(), Jt[j + 1].copy()
                Jt[j] = cs * x + sn * y
                Jt[j + 1] = cs * y - sn * x
        self.q = q - 1

    def upper_solve(self, x: np.ndarray) -> np.ndarray:
        """R^-1 x for the q x q active block, back substitution (upper_solve)."""
        q, R = self.q, self.R
        x = x.copy()
        for i in range(q - 1, -1, -1):
            x[i] = (x[i] - _dot(R[i, i + 1:q], x[i + 1:q])) / R[i, i]
        return x

    def upper_transposed_solve(self, x: np.ndarray) -> np.ndarray:
        """R^-T x for the q x q active block, forward substitution (upper_transposed_solve)."""
        q, R = self.q, self.R
        x = x.copy()
        for i in range(q):
            x[i] = (x[i] - _dot_in_order(R[:i, i], x[:i])) / R[i, i]
        return x

    def most_violated(self, z: np.ndarray) -> tuple[int, int, float]:
        """Goldfarb-Idnani step 1: the most violated inactive constraint (violation above its
        tolerance FEAS_TOL (1 + ||a||_1 ||z||_inf + |bound|); first on ties: rows before
        bounds, lower before upper). Returns (constraint, side, violation), -1 if none."""
        p, m = self.p, self.m
        z_inf = float(np.max(np.abs(z)))
        values = np.concatenate((_matvec(p.A, z), z))
        scales = 1.0 + np.concatenate((self.row_norm1, np.ones(self.n))) * z_inf
        lowers = np.concatenate((p.lbA, p.lb))
        uppers = np.concatenate((p.ubA, p.ub))
        best, chosen, side = 0.0, -1, LOWER
        for c in range(m + self.n):
            if self.is_active[c] != 0:
                continue
            lower, upper = lowers[c], uppers[c]
            if _present(lower):
                v = lower - values[c]
                if v > FEAS_TOL * (scales[c] + abs(lower)) and v > best:
                    best, chosen, side = v, c, LOWER
            if _present(upper):
                v = values[c] - upper
                if v > FEAS_TOL * (scales[c] + abs(upper)) and v > best:
                    best, chosen, side = v, c, UPPER
        return chosen, side, float(best)

    def result(self, z: np.ndarray, status: int, iterations: int) -> QPResult:
        y_rows, y_bounds = np.zeros(self.m), np.zeros(self.n)
        for k in range(self.q):
            c = self.active_constraint[k]
            y = self.u[k] if self.active_side[k] == LOWER else -self.u[k]
            if c < self.m:
                y_rows[c] = y
            else:
                y_bounds[c - self.m] = y
        active = WorkingSet(tuple(self.active_constraint[:self.q]),
                            tuple(self.active_side[:self.q]))
        return QPResult(z=z, status=status, active=active, y_rows=y_rows, y_bounds=y_bounds,
                        iterations=iterations)


def _check_problem(problem: QPProblem) -> QPProblem:
    H = np.asarray(problem.H, dtype=float)
    n = H.shape[0] if H.ndim == 2 else 0
    if H.ndim != 2 or H.shape != (n, n) or n < 1:
        raise QPInputError(f"H must be square n x n with n >= 1, got shape {H.shape}")
    A = np.asarray(problem.A, dtype=float).reshape(-1, n)
    m = A.shape[0]
    arrays = {}
    for name, size in (("g", n), ("lbA", m), ("ubA", m), ("lb", n), ("ub", n)):
        value = np.asarray(getattr(problem, name), dtype=float).reshape(-1)
        if value.shape != (size,):
            raise QPInputError(f"{name} must have {size} entries, got {value.shape[0]}")
        arrays[name] = value
    T = H_w = None
    if (problem.T is None) != (problem.H_w is None):
        raise QPInputError("a change of variables needs both T and H_w")
    if problem.T is not None:
        T, H_w = np.asarray(problem.T, dtype=float), np.asarray(problem.H_w, dtype=float)
        if T.shape != (n, n) or H_w.shape != (n, n):
            raise QPInputError(f"T and H_w must be {n} x {n}, got {T.shape} and {H_w.shape}")
    return QPProblem(H=H, A=A, T=T, H_w=H_w, **arrays)


def _check_working_set(ws: WorkingSet | None, n: int, m: int) -> WorkingSet:
    if ws is None:
        return WorkingSet()
    if len(ws.constraints) != len(ws.sides) or len(ws.constraints) > n:
        raise QPInputError("warm start: constraints and sides must have one length <= n")
    for c, side in zip(ws.constraints, ws.sides):
        if not 0 <= c < m + n or side not in (LOWER, UPPER):
            raise QPInputError(f"warm start: bad entry (constraint {c}, side {side})")
    return ws


# _add_violated's result when its constraint joined the active set (qp.c CONSTRAINT_ADDED).
CONSTRAINT_ADDED = -2


def _bounds_crossed(ws: _Workspace) -> bool:
    """Crossed bounds (lower > upper on a constraint): no common point (bounds_crossed)."""
    p = ws.p
    lowers, uppers = np.concatenate((p.lbA, p.lb)), np.concatenate((p.ubA, p.ub))
    return any(_present(lowers[c]) and _present(uppers[c]) and lowers[c] > uppers[c]
               for c in range(ws.m + ws.n))


def _change_variables(L: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Jt = U_w^-1 T' (change_variables) from the reversed factor L = P U_w P (P the
    reversal): column i is P L^-1 P T[i]', by forward substitution (_lower_solve: the
    entries before row n-1-i, where P T[i]' is zero, stay exact zeros, as the C's
    substitution from that row gives), so that Jt is upper triangular."""
    n = T.shape[0]
    Jt = np.zeros((n, n))
    for i in range(n):
        b = np.zeros(n)
        b[n - 1 - i:] = T[i, i::-1]
        Jt[:, i] = _lower_solve(L, b)[::-1]
    return Jt


def _resumed_minimizer(ws: _Workspace) -> np.ndarray:
    """A resumed solve keeps the factors: z0 = -H^-1 g = -J J' g (resumed_minimizer)."""
    ws.inverted = True
    return -_matvec_transposed(ws.Jt, _matvec(ws.Jt, ws.p.g))


def _factor_hessian(ws: _Workspace, warm_start: WorkingSet,
                    update: tuple[np.ndarray, float] | None = None) -> np.ndarray | None:
    """Step 0 (factor_hessian): H = L_H L_H', Jt = L_H^-1 (J = L_H^-T; the C code forms it
    when first needed, with the same values), the unconstrained minimizer
    z0 = -L_H^-T L_H^-1 g (the dual feasible starting point with no active constraint), and
    the warm start factored in; with a change of variables H_w = U_w U_w' in reversed order
    (U_w = P L P with L the Cholesky factor of P H_w P, P the reversal; the updates' rows
    reversed too), Jt = U_w^-1 T' (upper triangular) and z0 = -J J' g. update = (U, scale):
    the Hessian is H (H_w) + scale^2 U'U, factored by rank-one updates of H's (H_w's)
    factor (qp_solve_updated). None if H (H_w) is not positive definite."""
    T = ws.p.T
    if T is None:
        hessian, reverse = ws.p.H, slice(None)
    else:  # its lower triangle, reversed (reverse_lower)
        H_w = np.tril(ws.p.H_w) + np.tril(ws.p.H_w, -1).T
        hessian, reverse = H_w[::-1, ::-1], slice(None, None, -1)
    H_factor = _cholesky(hessian)
    if H_factor is None:
        return None
    if update is not None:
        U, scale = update
        for row in U:
            _cholesky_update(H_factor, scale * row[reverse])
    ws.H_factor = H_factor
    if T is None:
        ws.Jt = _lower_inverse(H_factor)
        z0 = -_lower_transposed_solve(H_factor, _lower_solve(H_factor, ws.p.g))
    else:  # change_variables: Jt = U_w^-1 T', then z0 = -J J' g
        ws.Jt = _change_variables(H_factor, T)
        z0 = _resumed_minimizer(ws)
    _add_warm_start(ws, warm_start)
    return z0


def _add_warm_start(ws: _Workspace, warm_start: WorkingSet) -> None:
    """Factor the working set in order, skipping absent bounds, repeated and dependent
    constraints (add_warm_start)."""
    for c, side in zip(warm_start.constraints, warm_start.sides):
        if ws.is_active[c] != 0 or not _present(ws.side_bound(c, side)):
            continue
        d = ws.transformed_normal(c, side)
        dnorm2 = _dot(d, d)
        d2norm2 = _dot(d[ws.q:], d[ws.q:])
        if d2norm2 <= DEP_TOL * DEP_TOL * dnorm2:
            continue
        ws.add_constraint(d, c, side, np.sqrt(dnorm2), 0.0)


def _solve_qp(problem: QPProblem, warm_start: WorkingSet, max_iterations: int,
              resume_from: _Workspace | None = None,
              update: tuple[np.ndarray, float] | None = None) -> tuple[QPResult, _Workspace]:
    """qp_solve of c_runtime/qp/qp.c (solve) on a checked problem; also returns the
    factorization. resume_from: the factorization of a solve that stopped on its iteration
    limit, on a problem with the same H and A: qp_resume (warm_start is not read)."""
    if resume_from is not None:
        ws = copy.deepcopy(resume_from)
        ws.p = problem
    else:
        ws = _Workspace(problem)
    zeros = np.zeros(ws.n)
    if _bounds_crossed(ws):
        ws.q = 0
        return ws.result(zeros, INFEASIBLE, 0), ws
    if resume_from is not None:
        z0 = _resumed_minimizer(ws)
    else:
        z0 = _factor_hessian(ws, warm_start, update)
        if z0 is None:
            return ws.result(zeros, NOT_POSITIVE_DEFINITE, 0), ws
    z, iterations, hit_limit = _dual_feasible_start(ws, z0, max_iterations)
    if hit_limit:
        return ws.result(z, MAX_ITERATIONS, iterations), ws
    z, iterations, status = _iterate(ws, z, iterations, max_iterations)
    return ws.result(z, status, iterations), ws


def _dual_feasible_start(ws: _Workspace, z0: np.ndarray,
                         max_iterations: int) -> tuple[np.ndarray, int, bool]:
    """From the factored working set, drop the most negative multiplier of the
    equality-constrained problem until all are >= 0 (dual_feasible_start): (z, the drops,
    whether the iteration limit stopped them)."""
    iterations = 0
    hit_limit = False
    while True:
        q = ws.q
        # e = b_W - N'z0, v = R^-T e, u = R^-1 v (the EQP multipliers); z = z0 + J1 v.
        e = np.array([ws.side_violation(ws.active_constraint[k], ws.active_side[k], z0)
                      for k in range(q)])
        v = ws.upper_transposed_solve(e)
        ws.u[:q] = ws.upper_solve(v)
        l, most_negative = -1, 0.0
        for k in range(q):
            if ws.u[k] < most_negative:
                most_negative, l = ws.u[k], k
        if l < 0:
            break
        if iterations >= max_iterations:
            hit_limit = True
            break
        ws.drop_constraint(l)
        iterations += 1
    z = np.add.accumulate(np.vstack((z0, v[:, None] * ws.Jt[:ws.q])), axis=0)[-1]
    return z, iterations, hit_limit


def _step_directions(ws: _Workspace, cp: int, side: int):
    """(a) d = J'n_p, the dual direction r = R^-1 d1 (step_directions): (whether n_p depends
    on the active normals, d, ||d||, ||d2||^2, r)."""
    q = ws.q
    d = ws.transformed_normal(cp, side)
    dnorm2 = _dot(d, d)
    dnorm = np.sqrt(dnorm2)
    d2norm2 = _dot(d[q:], d[q:])
    r = ws.upper_solve(d[:q])
    return d2norm2 <= DEP_TOL * DEP_TOL * dnorm2, d, dnorm, d2norm2, r


def _partial_step(ws: _Workspace, r: np.ndarray, dnorm: float) -> tuple[int, float]:
    """(b) The partial step length t1: the first active multiplier to reach zero along -r,
    only significantly positive r_j counting (partial_step): (its position or -1, t1)."""
    t1, l = 0.0, -1
    for k in range(ws.q):
        if r[k] * ws.normal_norm[k] > DEP_TOL * dnorm:
            ratio = max(ws.u[k], 0.0) / r[k]
            if l < 0 or ratio < t1:
                t1, l = ratio, k
    return l, t1


def _add_violated(ws: _Workspace, cp: int, side: int, violation: float, z: np.ndarray,
                  iterations: int, max_iterations: int) -> tuple[np.ndarray, int, int]:
    """Step 2: steps towards the violated constraint p until a full step adds it
    (add_violated): (z, iterations, CONSTRAINT_ADDED or the status the solve ends with)."""
    u_plus = 0.0  # multiplier of p while it is being added
    while True:
        q = ws.q
        if iterations >= max_iterations:
            return z, iterations, MAX_ITERATIONS
        dependent, d, dnorm, d2norm2, r = _step_directions(ws, cp, side)
        l, t1 = _partial_step(ws, r, dnorm)
        # (c) no primal step (n_p depends on the active normals) and no dual step:
        # the constraints are infeasible.
        if dependent and l < 0:
            return z, iterations, INFEASIBLE
        if dependent:
            # (d) dual step only: z unchanged, drop l.
            ws.u[:q] -= t1 * r
            u_plus += t1
            ws.drop_constraint(l)
            iterations += 1
            continue
        # (e) full step length t2 makes p active (n_p' step = ||d2||^2).
        t2 = violation / d2norm2
        step = _matvec_transposed(ws.Jt[q:], d[q:])
        full = l < 0 or t2 <= t1
        t = t2 if full else t1
        z = z + t * step
        ws.u[:q] -= t * r
        u_plus += t
        iterations += 1
        if full:
            # full step: p joins the active set; back to step 1.
            ws.add_constraint(d, cp, side, dnorm, u_plus)
            return z, iterations, CONSTRAINT_ADDED
        # partial step: drop l, p stays violated by the rest.
        violation -= t * d2norm2
        ws.drop_constraint(l)


def _iterate(ws: _Workspace, z: np.ndarray, iterations: int,
             max_iterations: int) -> tuple[np.ndarray, int, int]:
    """The Goldfarb-Idnani iterations from a dual feasible z (iterate): step 1 chooses the
    most violated constraint (none: z is optimal), step 2 adds it. (z, iterations, status)."""
    while True:
        cp, side, violation = ws.most_violated(z)
        if cp < 0:
            return z, iterations, SOLVED
        z, iterations, status = _add_violated(ws, cp, side, violation, z, iterations,
                                              max_iterations)
        if status != CONSTRAINT_ADDED:
            return z, iterations, status


def solve_qp(problem: QPProblem, warm_start: WorkingSet | None = None,
             max_iterations: int = 1000) -> QPResult:
    """Solve the QP by the Goldfarb-Idnani dual active-set method (c_runtime/qp/qp.h).

    warm_start: an ordered working set (e.g. the previous result's `active`). Raises
    QPInputError for bad dimensions or a bad warm start (the C code's INVALID_INPUT).
    """
    if max_iterations < 0:
        raise QPInputError("max_iterations must be >= 0")
    problem = _check_problem(problem)
    n, m = problem.H.shape[0], problem.A.shape[0]
    result, _ = _solve_qp(problem, _check_working_set(warm_start, n, m), max_iterations)
    return result


# -- QCQP ------------------------------------------------------------------------------------
GROWTH = 10.0  # before a feasible lam is known, one step grows lam at most this much
MODEL_STEPS = 20  # Newton steps on the residual model per multiplier step
# The model has no slope where s <= SLOPE_TOL trace(K) rho2: K's rounding errors, about
# n MACHINE_EPS trace(K), dominate s below that (qcqp.c).
SLOPE_TOL = 256.0 * MACHINE_EPS


def _objective(problem: QPProblem, z: np.ndarray) -> float:
    """1/2 z'Hz + g'z from the lower triangle of H (objective); with a change of variables
    (H not read) 1/2 w'H_w w + g'z, with T w = z by forward substitution."""
    H, x = problem.H, z
    if problem.T is not None:
        H, T = problem.H_w, problem.T
        x = np.zeros(z.shape[0])
        for i in range(z.shape[0]):
            x[i] = (z[i] - _dot(T[i, :i], x[:i])) / T[i, i]
    quadratic = 0.0
    for i in range(x.shape[0]):
        quadratic += x[i] * (2.0 * _dot(H[i, :i], x[:i]) + H[i, i] * x[i])
    return 0.5 * quadratic + _dot(problem.g, z)


def _objective_bound(problem: QPProblem) -> float | None:
    """Upper bound of the objective over the box (s_i = max |bound_i|):
    1/2 sum_ij |H_ij| s_i s_j + sum_i |g_i| s_i; with a change of variables (H not read)
    1/2 sum_ij |(H_w)_ij| sigma_i sigma_j + sum_i |g_i| s_i, with
    sigma_i = (s_i + sum_{k<i} |T_ik| sigma_k) / |T_ii| >= |w_i| for T w = z in the box. None
    if a bound is absent (objective_bound)."""
    lower, upper = np.abs(problem.lb), np.abs(problem.ub)
    if not (np.all(lower < INF) and np.all(upper < INF)):
        return None
    s = np.where(lower > upper, lower, upper)
    x, H = s, np.abs(problem.H if problem.T is None else problem.H_w)
    if problem.T is not None:
        T = np.abs(problem.T)
        x = np.zeros(s.shape[0])
        for i in range(s.shape[0]):
            terms = np.concatenate(([s[i]], T[i, :i] * x[:i]))  # summed from s_i on
            x[i] = float(np.add.accumulate(terms)[-1]) / T[i, i]
    quadratic = linear = 0.0
    for i in range(s.shape[0]):
        quadratic += x[i] * (2.0 * _dot_in_order(H[i, :i], x[:i]) + H[i, i] * x[i])
        linear += abs(problem.g[i]) * s[i]
    return 0.5 * quadratic + linear


class _ResidualModel:
    """The residual of the QP solution as a function of lam = lam_c + mu with the active set
    of the QP at lam_c held: z(mu) = z_c + J2 y(mu) (J2' H_lam_c J2 = I) gives
    Lq z(mu) + cq = (I + 2 mu K)^-1 e, e = Lq z_c + cq, K = M M', M = Lq J2 (p x p).
    Before the C code has formed J (q = 0), J2 = L_H^-T, so M' = L_H^-1 Lq' (forward
    substitutions) and J2 y = L_H^-T y."""

    def __init__(self, Lq: np.ndarray, factor: _Workspace, residual: np.ndarray):
        q, n = factor.q, factor.n
        p = Lq.shape[0]
        self.p = p
        self.e = residual
        M = np.zeros((p, n - q))
        for a in range(p):
            M[a] = (_matvec(factor.Jt[q:], Lq[a]) if factor.inverted
                    else _lower_solve(factor.H_factor, Lq[a]))
        self.M = M
        self._gram()

    def _gram(self) -> None:
        """K = M M'."""
        p, M = self.p, self.M
        K = np.zeros((p, p))
        for a in range(p):
            for b in range(a + 1):
                K[a, b] = K[b, a] = _dot(M[a], M[b])
        self.K = K

    def held(self, residual: np.ndarray) -> None:
        """The model after _hold, which rotated M's columns with J2's (its companion): column
        0 now belongs to the new J1 and leaves M. residual: e at the held point."""
        self.M = self.M[:, 1:].copy()
        self.e = residual
        self._gram()

    def released(self, Lq: np.ndarray, factor: _Workspace, residual: np.ndarray) -> None:
        """The model after _release, which moved row q of Jt (q after the drop) from J1 to J2:
        M gains Lq times it as its column 0. residual: e at the released point."""
        q = factor.q
        column = np.array([_matvec(factor.Jt[q:q + 1], Lq[a])[0] for a in range(self.p)])
        self.M = np.hstack((column[:, None], self.M))
        self.e = residual
        self._gram()

    def eval(self, mu: float) -> tuple[float, float] | None:
        """(rho2, s): rho2 = ||w||^2, w = (I + 2 mu K)^-1 e, s = w'(I + 2 mu K)^-1 K w
        (d rho2/d mu = -4 s); None if I + 2 mu K is not positive definite."""
        if mu == 0.0:  # I + 2 mu K = I: w = e and t = K e, without a factor
            self.w = self.e.copy()
            return _dot(self.w, self.w), _dot(self.w, _matvec(self.K, self.w))
        model_factor = _cholesky(np.eye(self.p) + (2.0 * mu) * self.K)  # of I + 2 mu K
        if model_factor is None:
            return None
        w = _lower_transposed_solve(model_factor, _lower_solve(model_factor, self.e))
        t = _lower_transposed_solve(model_factor,
                                    _lower_solve(model_factor, _matvec(self.K, w)))
        self.w = w
        return _dot(w, w), _dot(w, t)

    def predict(self, lam: float, lam_lo: float, has_hi: bool, lam_hi: float, rho_t: float,
                band: float) -> float | None:
        """The lam in [lam_lo, lam_hi] where the model reaches rho_t: Newton on 1/rho(mu)
        (concave in mu, so the iterates converge monotonically from the left), until rho2 is
        within band of rho_t^2 (then self.converged, with self.w and self.mu there), at a
        clamped end, where the slope vanishes (SLOPE_TOL), or after MODEL_STEPS steps. None
        when the model has no slope at mu = 0."""
        rho_t2 = rho_t * rho_t
        mu = 0.0
        self.converged = False
        trace_K = 0.0
        for a in range(self.p):
            trace_K += self.K[a, a]
        slope_tol = SLOPE_TOL * trace_K
        value = self.eval(mu)
        if value is None or not value[1] > slope_tol * value[0]:
            return None
        rho2, s = value
        for _ in range(MODEL_STEPS):
            rho = np.sqrt(rho2)
            nxt = mu + (rho - rho_t) * rho2 / (2.0 * rho_t * s)
            if nxt < lam_lo - lam:
                nxt = lam_lo - lam
            if has_hi and nxt > lam_hi - lam:
                nxt = lam_hi - lam
            if nxt == mu:
                break
            mu = nxt
            value = self.eval(mu)
            if value is None:
                break
            rho2, s = value
            if abs(rho2 - rho_t2) <= band:
                self.converged = True
                break
            if not s > slope_tol * rho2:
                break
        self.mu = mu
        return lam + mu

    def dual_feasible(self, Lq: np.ndarray, factor: _Workspace, mu: float) -> bool:
        """Whether the multipliers of the model's working set stay >= 0 at lam_c + mu (as in
        solution)."""
        if self.eval(mu) is None:
            return False
        q = factor.q
        v = _matvec_transposed(Lq, self.w)
        u = factor.upper_solve(_matvec(factor.Jt[:q], v))
        return all(factor.u[k] + (2.0 * mu) * u[k] >= 0.0 for k in range(q))

    def solution(self, Lq: np.ndarray, factor: _Workspace, z_c: np.ndarray
                 ) -> tuple[QPResult | None, tuple[int, int] | None]:
        """The QP solution at lam_c + mu (after a converged prediction) with the working set W
        of the factorization held: z = z_c + J2 y, y = -2 mu M'w, and the active multipliers
        u = u_c + 2 mu R^-1 J1' Lq'w (the KKT system of W: J1'H_c J2 = 0, J1'N = R). Returns
        (the solution, None) if it is optimal (u >= 0, no inactive constraint violated), else
        (None, the change of W it needs): (LEAVE, k, 0) for the active position k of the most
        negative multiplier, or, when every u >= 0, (ENTER, c, side) for the most violated
        inactive constraint."""
        q, n, m = factor.q, factor.n, factor.m
        two_mu = 2.0 * self.mu
        z = z_c.copy()
        y = np.array([-two_mu * _dot_in_order(self.M[:, k], self.w) for k in range(n - q)])
        if factor.inverted:
            for k in range(n - q):
                z = z + y[k] * factor.Jt[q + k]
        else:
            z = z + _lower_transposed_solve(factor.H_factor, y)
        v = _matvec_transposed(Lq, self.w)
        u = factor.upper_solve(_matvec(factor.Jt[:q], v))
        most_negative, leaving = 0.0, -1
        for k in range(q):
            u[k] = factor.u[k] + two_mu * u[k]
            if u[k] < most_negative:
                most_negative, leaving = u[k], k
        if leaving >= 0:
            return None, (LEAVE, leaving, 0)
        entering, side, _ = factor.most_violated(z)
        if entering >= 0:
            return None, (ENTER, entering, side)
        y_rows, y_bounds = np.zeros(m), np.zeros(n)
        for k in range(q):
            c = factor.active_constraint[k]
            y = u[k] if factor.active_side[k] == LOWER else -u[k]
            if c < m:
                y_rows[c] = y
            else:
                y_bounds[c - m] = y
        active = WorkingSet(tuple(factor.active_constraint[:q]), tuple(factor.active_side[:q]))
        return QPResult(z=z, status=SOLVED, active=active, y_rows=y_rows, y_bounds=y_bounds,
                        iterations=0), None


def _hold(factor: _Workspace, z_c: np.ndarray, c: int, side: int,
          companion: np.ndarray | None = None) -> np.ndarray | None:
    """Adds constraint c (side) to the factorization's working set at its own lam (no QP):
    Goldfarb-Idnani's full step onto it from z_c, without drops (a multiplier may turn
    negative: the model's solution tests them at the predicted lam). Returns the point of
    the enlarged working set, or None if c depends on the active normals (qp_hold in C).
    companion: rotated with J2's columns (add_constraint)."""
    d = factor.transformed_normal(c, side)
    q = factor.q
    dnorm2 = _dot(d, d)
    d2norm2 = _dot(d[q:], d[q:])
    if d2norm2 <= DEP_TOL * DEP_TOL * dnorm2:
        return None
    r = factor.upper_solve(d[:q])
    t = factor.side_violation(c, side, z_c) / d2norm2
    z = z_c + t * _matvec_transposed(factor.Jt[q:], d[q:])
    factor.u[:q] -= t * r
    factor.add_constraint(d, c, side, np.sqrt(dnorm2), t, companion)
    return z


def _release(factor: _Workspace, z_c: np.ndarray, l: int) -> np.ndarray:
    """Drops the active constraint at position l from the factorization's working set at its
    own lam (no QP), the mirror of _hold: the equality-constrained minimizer of the reduced
    set is z_c - u_l J2 J2' n_l and its multipliers u + u_l R^-1 J1' n_l (J, R after the
    drop; n_l is c's normal on its side). Returns that point (qp_release in C)."""
    c, side, u_l = factor.active_constraint[l], factor.active_side[l], float(factor.u[l])
    factor.drop_constraint(l)
    d = factor.transformed_normal(c, side)
    q = factor.q
    factor.u[:q] += u_l * factor.upper_solve(d[:q])
    return z_c + (-u_l) * _matvec_transposed(factor.Jt[q:], d[q:])


def _reach(base: float, steps: int) -> float:
    """The largest lam that `steps` growth-limited multiplier steps reach from base."""
    for _ in range(steps):
        base *= GROWTH
    return base


def qp_setup_work(charges: WorkCharges, lam: float, warm_start_size: int) -> int:
    """The work charged for one QP of a search at lam, before its iterations."""
    return (charges.qp + (charges.hessian if lam > 0.0 else 0)
            + charges.warm_start * warm_start_size)


@dataclass(frozen=True)
class QCQPLimits:
    """The limits of a search (qcqp.h qcqp_limits; solve_qcqp's keyword arguments)."""

    lam_max: float = np.inf  # > 0: the multiplier's cap (soft constraint); inf: hard
    max_iterations: int = 1000  # active-set iterations summed over the search's QPs
    max_multiplier_steps: int = 20  # lam values tried after lam_start
    max_work: int = UNLIMITED_WORK  # work units (WORK_*)
    tolerance: float = 1e-6  # the relative band of h, in (0, 1)


# Whether the objective's upper bound over the box (the hard search's infeasibility
# certificate) is still to be computed, absent (a bound is infinite) or known (qcqp.c).
BOUND_NOT_COMPUTED, BOUND_ABSENT, BOUND_KNOWN = range(3)
# What a phase of the search found (qcqp.c search_verdict): it goes on, it stops (the result
# follows from the best or the last QP: _search_end) or it is done (_Search.result).
SEARCH_GOES_ON, SEARCH_STOPS, SEARCH_DONE = range(3)


@dataclass
class _Search:
    """The state of one multiplier search, shared by the phases of solve_qcqp (qcqp.c
    search_state)."""

    problem: QPProblem
    Lq: np.ndarray
    cq: np.ndarray
    r2: float
    limits: QCQPLimits
    warm: WorkingSet  # the warm start of the next QP
    resume: QCQPResult | None  # the stopped search the first QP resumes
    Lq_w: np.ndarray | None = None  # Lq T with the problem's change of variables
    charges: WorkCharges = field(init=False)
    LtL: np.ndarray = field(init=False)  # Lq'Lq (lower triangle)
    Ltc: np.ndarray = field(init=False)  # Lq'cq
    H_low: np.ndarray = field(init=False)
    soft: bool = field(init=False)
    lam_scale: float = field(init=False)  # the lam at which 2 lam Lq'Lq weighs as much as H
    rho_t: float = field(init=False)  # the residual the model aims at: the band's middle
    band: float = field(init=False)  # the model's tolerance on rho2
    lam: float = 0.0  # the multiplier of the next QP
    lam_c: float = 0.0  # that of the last one
    lo: float = 0.0  # the bracket: h(lo) > 0 >= h(hi), each once known
    hi: float = 0.0
    lo_known: bool = False
    hi_known: bool = False
    best: QPResult | None = None  # the smallest feasible lam's QP so far
    best_lam: float = 0.0
    best_h: float = 0.0
    trial: QPResult | None = None  # the last QP
    trial_lam: float = 0.0
    trial_h: float = 0.0
    factor: _Workspace | None = None  # the last QP's factorization
    residual: np.ndarray | None = None  # Lq z + cq of the last QP
    model: _ResidualModel | None = None
    bound: int = BOUND_NOT_COMPUTED
    F_ub: float = 0.0
    steps: int = 0
    iterations: int = 0
    work: int = 0
    result: QCQPResult | None = None  # written when SEARCH_DONE

    def __post_init__(self) -> None:
        """The search at its start (qcqp.c start_search): lam = min(lam_start, lam_max)
        (set by the caller), nothing known, and its scales."""
        n = self.problem.H.shape[0]
        self.charges = work_charges(n, self.Lq.shape[0])
        self.LtL = np.tril(np.add.accumulate(self.Lq[:, :, None] * self.Lq[:, None, :],
                                             axis=0)[-1])
        self.Ltc = _matvec_transposed(self.Lq, self.cq)
        self.H_low = np.tril(self.problem.H)
        self.soft = self.limits.lam_max < INF
        if self.problem.T is None:
            trace_H = float(np.add.accumulate(np.diag(self.problem.H))[-1])
            trace_LtL = float(np.add.accumulate(np.diag(self.LtL))[-1])
        else:  # in w (H not read): H_w and Lq_w, the Hessians the solver factors
            trace_H = float(np.add.accumulate(np.diag(self.problem.H_w))[-1])
            columns2 = np.add.accumulate(self.Lq_w * self.Lq_w, axis=0)[-1]
            trace_LtL = float(np.add.accumulate(columns2)[-1])
        self.lam_scale = trace_H / (2.0 * trace_LtL) if trace_LtL > 0.0 else 1.0
        self.rho_t = np.sqrt(self.r2 * (1.0 - 0.5 * self.limits.tolerance))
        self.band = 0.05 * self.limits.tolerance * self.r2

    def finish(self, status: int, qp: QPResult, lam: float, h: float) -> int:
        """The result, with the search's counts (qcqp.c finish): one that rounding broke (a
        non-finite z, lam or h: beyond INF or NaN) is no solution. Returns SEARCH_DONE."""
        if status in (SOLVED, INEXACT, PENALIZED) and not (
                np.all(np.abs(qp.z) < INF) and abs(lam) < INF and abs(h) < INF):
            status = NOT_POSITIVE_DEFINITE
        self.result = QCQPResult(z=qp.z.copy(), status=status, lam=float(lam), h=float(h),
                                 multiplier_steps=self.steps, iterations=self.iterations,
                                 qp=qp, work=self.work)
        return SEARCH_DONE


def _check_search_input(problem: QPProblem, Lq, cq, r2: float, lam_start: float,
                        limits: QCQPLimits, resume: QCQPResult | None):
    """The checked problem, Lq and cq, or QPInputError (qcqp.c valid_search)."""
    problem = _check_problem(problem)
    n = problem.H.shape[0]
    Lq = np.asarray(Lq, dtype=float).reshape(-1, n)
    cq = np.asarray(cq, dtype=float).reshape(-1)
    if Lq.shape[0] < 1 or cq.shape != (Lq.shape[0],):
        raise QPInputError(f"Lq must be p x {n} and cq of length p >= 1")
    if not (0.0 < r2 < INF) or not (0.0 <= lam_start < INF) or not (
            0.0 < limits.tolerance < 1.0):
        raise QPInputError("need 0 < r2, 0 <= lam_start (finite) and 0 < tolerance < 1")
    if not limits.lam_max > 0.0:
        raise QPInputError("need lam_max > 0 (inf for a hard constraint)")
    if limits.max_iterations < 0 or limits.max_multiplier_steps < 0 or limits.max_work < 0:
        raise QPInputError("max_iterations, max_multiplier_steps and max_work must be >= 0")
    if resume is not None and not resume.resumable:
        raise QPInputError("resume needs a resumable result (a search stopped in a QP)")
    return problem, Lq, cq


def _solve_at_multiplier(s: _Search) -> int:
    """The QP of the Lagrangian at lam: H + 2 lam Lq'Lq, g + 2 lam Lq'cq, if the work budget
    covers its setup; its iterations get what is left (qcqp.c solve_at_multiplier).
    SEARCH_STOPS when the budget does not cover a QP after the first; SEARCH_DONE when it
    does not cover the first, or when the QP fails."""
    n, m = s.problem.H.shape[0], s.problem.A.shape[0]
    resumed = s.resume is not None and s.trial is None
    setup = s.charges.resume if resumed else qp_setup_work(s.charges, s.lam,
                                                           len(s.warm.constraints))
    if s.work + setup > s.limits.max_work:
        if s.trial is None:
            return s.finish(MAX_ITERATIONS, QPResult(
                z=np.zeros(n), status=MAX_ITERATIONS, active=s.warm, y_rows=np.zeros(m),
                y_bounds=np.zeros(n), iterations=0), s.lam, 0.0)
        return SEARCH_STOPS
    two_lam = 2.0 * s.lam
    p = s.problem
    lam_problem = QPProblem(H=s.H_low + two_lam * s.LtL, g=p.g + two_lam * s.Ltc, A=p.A,
                            lbA=p.lbA, ubA=p.ubA, lb=p.lb, ub=p.ub, T=p.T, H_w=p.H_w)
    # with a change of variables, H_w + 2 lam Lq_w'Lq_w by updates of H_w's factor
    # (qcqp.c solve_at_multiplier)
    update = (s.Lq_w, float(np.sqrt(two_lam))) if p.T is not None and s.lam != 0.0 else None
    trial, s.factor = _solve_qp(lam_problem, s.warm, min(
        s.limits.max_iterations - s.iterations,
        (s.limits.max_work - s.work - setup) // s.charges.iteration),
        s.resume.factor if resumed else None, update)
    s.iterations += trial.iterations
    s.work += setup + s.charges.iteration * trial.iterations
    if trial.status != SOLVED:
        if s.best is not None:
            return s.finish(INEXACT, s.best, s.best_lam, s.best_h)
        s.finish(trial.status, trial, s.lam, 0.0)
        if trial.status == MAX_ITERATIONS:
            s.result.resumable, s.result.factor = True, s.factor
        return SEARCH_DONE
    s.trial = trial
    s.warm = trial.active
    return SEARCH_GOES_ON


def _infeasibility_certified(s: _Search, z: np.ndarray, h: float) -> bool:
    """The dual certificate of a hard search at an infeasible lam > 0: phi(lam) = f(z) + lam h
    above the objective's upper bound over the box (qcqp.c infeasibility_certified)."""
    if s.bound == BOUND_NOT_COMPUTED:
        bound = _objective_bound(s.problem)
        s.bound, s.F_ub = (BOUND_ABSENT, 0.0) if bound is None else (BOUND_KNOWN, bound)
    if s.bound != BOUND_KNOWN:
        return False
    phi = _objective(s.problem, z) + s.lam * h
    return phi - s.F_ub > FEAS_TOL * (s.F_ub + abs(phi))


def _assess_trial(s: _Search) -> int:
    """What the trial's h(lam) = ||Lq z + cq||^2 - r2 says (qcqp.c assess_trial): feasible,
    the bracket's upper end and the best so far when the smallest (SOLVED at lam = 0 or in
    the band); infeasible, its lower end (PENALIZED at a soft search's lam_max, INFEASIBLE
    by a hard search's dual certificate)."""
    lam, trial = s.lam, s.trial
    s.residual = _matvec(s.Lq, trial.z) + s.cq
    rho2 = _dot(s.residual, s.residual)
    h = rho2 - s.r2
    s.trial_lam, s.trial_h = lam, h
    if h <= 0.0:
        if s.best is None or lam < s.best_lam:
            s.best, s.best_lam, s.best_h = trial, lam, h
        s.hi, s.hi_known = lam, True
        if lam == 0.0 or h >= -s.limits.tolerance * s.r2:
            return s.finish(SOLVED, trial, lam, h)
    else:
        s.lo, s.lo_known = lam, True
        if s.soft and lam == s.limits.lam_max:
            return s.finish(PENALIZED, trial, lam, h)
        if not s.soft and lam > 0.0 and _infeasibility_certified(s, trial.z, h):
            return s.finish(INFEASIBLE, trial, lam, h)
    return SEARCH_GOES_ON


def _may_take_step(s: _Search) -> bool:
    """Within the multiplier limit, a bracket wider than the rounding noise of h, and the
    residual model within the budget (charged here; qcqp.c may_take_step)."""
    if s.steps >= s.limits.max_multiplier_steps:
        return False
    if s.lo_known and s.hi_known and s.hi - s.lo <= np.sqrt(MACHINE_EPS) * s.hi:
        return False
    if s.work + s.charges.model > s.limits.max_work:
        return False
    s.work += s.charges.model
    return True


def _next_multiplier(s: _Search) -> tuple[int, bool]:
    """The next lam: the root of the residual model of the last QP's active set, safeguarded
    (qcqp.c next_multiplier); (verdict, whether the converged prediction was kept)."""
    lam, hi = s.lam, s.hi
    s.model = _ResidualModel(s.Lq, s.factor, s.residual)
    nxt = s.model.predict(lam, s.lo if s.lo_known else 0.0, s.hi_known, hi, s.rho_t, s.band)
    newton_ok = nxt is not None and bool(np.isfinite(nxt)) and abs(nxt) < INF
    model_next = nxt
    if s.hi_known:
        left = s.lo if s.lo_known else 0.0
        if newton_ok and left < nxt < hi:
            pass  # Newton point inside the bracket
        elif newton_ok and not s.lo_known and nxt <= 0.0:
            nxt = 0.0  # lam = 0 not tried yet: it may be the solution
        else:
            nxt = 0.5 * (left + hi)
    else:
        # no feasible lam yet (h > 0 here, so a Newton step increases lam)
        base = lam if lam > s.lam_scale else s.lam_scale
        if not newton_ok or nxt <= lam:
            nxt = 2.0 * base  # no slope, or no progress (rounding)
        elif nxt > GROWTH * base:
            if not s.soft:
                reach = _reach(base, s.limits.max_multiplier_steps - s.steps)
                if nxt > reach and s.model.dual_feasible(s.Lq, s.factor, reach - lam):
                    return SEARCH_STOPS, False  # the root is beyond the multiplier budget
            nxt = GROWTH * base
        if nxt > s.limits.lam_max:
            nxt = s.limits.lam_max
    s.lam_c = lam
    s.lam = float(nxt)
    s.steps += 1
    return SEARCH_GOES_ON, bool(newton_ok and s.model.converged and nxt == model_next)


def _solve_by_model(s: _Search) -> int:
    """The model's solution at a kept prediction: SOLVED without a QP if it is optimal there
    and h is in the band; a constraint that enters on the way joins the model's working set
    at lam_c, one whose multiplier turns negative leaves it, and the model predicts again, at
    most MODEL_CHANGES_PER_STEP times (qcqp.c solve_by_model)."""
    model, Lq, cq, factor = s.model, s.Lq, s.cq, s.factor
    z_c = s.trial.z
    changes = 0
    while True:
        solution, change = model.solution(Lq, factor, z_c)
        if solution is not None:
            residual = _matvec(Lq, solution.z) + cq
            h = _dot(residual, residual) - s.r2
            if 0.0 >= h >= -s.limits.tolerance * s.r2:
                return s.finish(SOLVED, solution, s.lam, h)
            return SEARCH_GOES_ON
        if changes >= MODEL_CHANGES_PER_STEP or s.work + s.charges.change > s.limits.max_work:
            return SEARCH_GOES_ON
        s.work += s.charges.change
        kind, c, side = change
        if kind == LEAVE:
            z_c = _release(factor, z_c, c)
            model.released(Lq, factor, _matvec(Lq, z_c) + cq)
        else:
            z_c = _hold(factor, z_c, c, side, model.M)
            if z_c is None:
                return SEARCH_GOES_ON
            model.held(_matvec(Lq, z_c) + cq)
        changes += 1
        nxt = model.predict(s.lam_c, s.lo if s.lo_known else 0.0, s.hi_known, s.hi, s.rho_t,
                            s.band)
        if nxt is None or not model.converged or not np.isfinite(nxt) or (
                s.hi_known and not nxt < s.hi) or nxt > s.limits.lam_max:
            return SEARCH_GOES_ON
        s.lam = float(nxt)


def _multiplier_step(s: _Search) -> int:
    """One multiplier step: the QP at lam, what its h says, the next lam (and the model's
    solution there when its prediction is kept; qcqp.c multiplier_step)."""
    verdict = _solve_at_multiplier(s)
    if verdict != SEARCH_GOES_ON:
        return verdict
    verdict = _assess_trial(s)
    if verdict != SEARCH_GOES_ON:
        return verdict
    if not _may_take_step(s):
        return SEARCH_STOPS
    verdict, model_kept = _next_multiplier(s)
    if verdict != SEARCH_GOES_ON or not model_kept:
        return verdict
    return _solve_by_model(s)


def _search_end(s: _Search) -> QCQPResult:
    """A search stopped before an exact solution: the best feasible QP as INEXACT, else the
    last QP (h > 0 there; soft: a plan of the penalty problem with the weight lam, INEXACT)."""
    if s.best is not None:
        s.finish(INEXACT, s.best, s.best_lam, s.best_h)
    else:
        s.finish(INEXACT if s.soft else MAX_ITERATIONS, s.trial, s.trial_lam, s.trial_h)
    return s.result


def solve_qcqp(problem: QPProblem, Lq: np.ndarray, cq: np.ndarray, r2: float,
               warm_start: WorkingSet | None = None, lam_start: float = 0.0,
               lam_max: float = np.inf, max_iterations: int = 1000,
               max_multiplier_steps: int = 20, tolerance: float = 1e-6,
               max_work: int = UNLIMITED_WORK,
               resume: QCQPResult | None = None,
               Lq_w: np.ndarray | None = None) -> QCQPResult:
    """The QP plus ||Lq z + cq||^2 <= r2, by a safeguarded Newton search on its multiplier lam
    (c_runtime/qp/qcqp.h): each lam is the QP with H + 2 lam Lq'Lq, g + 2 lam Lq'cq, warm-started
    from the previous lam's active set; SOLVED when lam = 0 is feasible or
    h = ||Lq z + cq||^2 - r2 is in [-tolerance r2, 0]. The limits (QCQPLimits): max_iterations
    bounds the active-set iterations summed over all QPs, max_multiplier_steps the lam values
    after lam_start, max_work the work units (WORK_*) of the whole search: each QP, iteration,
    residual model and model change is charged before it runs and runs only within the
    budget (qcqp.h). A search whose first QP the budget does not cover returns MAX_ITERATIONS
    with the warm start as its active set and z = 0. resume: a resumable result of a search on
    the same H, A, Lq and lam_max (the same linearization), whose first QP, at lam_start (that
    result's lam), continues the stopped one (qcqp_resume; warm_start is not read).
    A finite lam_max makes the constraint soft, the exact L1 penalty lam_max max(0, h): lam is
    capped there and, if h(lam_max) > 0, z(lam_max) is the solution (status PENALIZED); a
    soft search stopped by its multiplier limit with no feasible iterate returns the last QP
    solution (a plan of the penalty problem with the weight lam) as INEXACT.
    With a change of variables (problem.T, qp.h), Lq_w = Lq T is the ellipsoid's matrix in w
    (formed there like H_w) for the Hessians H_w + 2 lam Lq_w'Lq_w.
    """
    limits = QCQPLimits(lam_max=lam_max, max_iterations=max_iterations,
                        max_multiplier_steps=max_multiplier_steps, max_work=max_work,
                        tolerance=tolerance)
    problem, Lq, cq = _check_search_input(problem, Lq, cq, r2, lam_start, limits, resume)
    n, m = problem.H.shape[0], problem.A.shape[0]
    if (problem.T is None) != (Lq_w is None):
        raise QPInputError("Lq_w is needed with a change of variables T, and only then")
    if Lq_w is not None:
        Lq_w = np.asarray(Lq_w, dtype=float).reshape(Lq.shape)
    search = _Search(problem, Lq, cq, r2, limits, _check_working_set(warm_start, n, m), resume,
                     Lq_w)
    search.lam = min(float(lam_start), lam_max)
    verdict = SEARCH_GOES_ON
    while verdict == SEARCH_GOES_ON:
        verdict = _multiplier_step(search)
    return search.result if verdict == SEARCH_DONE else _search_end(search)
