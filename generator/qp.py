"""Dense QP (Goldfarb-Idnani dual active set) and QCQP (one exact ellipsoid), numpy mirror
of the C runtime (c_runtime/qp.c, c_runtime/qcqp.c): same operations in the same order, same
tie-breaking, tolerances and limits, so that in double both give the same active sets,
iteration counts and statuses. See c_runtime/qp.h and c_runtime/qcqp.h for the maths.

    minimize 1/2 z'Hz + g'z  s.t.  lbA <= A z <= ubA,  lb <= z <= ub
    (QCQP: and ||Lq z + cq||^2 <= r2)

Constraint numbering: c in [0, m) is row c of A, m + i is the bound on z_i; sides LOWER (-1)
and UPPER (+1). Multipliers: H z + g = A' y_rows + y_bounds (y > 0 lower side active,
y < 0 upper side active).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LOWER = -1
UPPER = 1

SOLVED = 0
MAX_ITERATIONS = 1
INFEASIBLE = 2
NOT_POSITIVE_DEFINITE = 3
INEXACT = 4  # QCQP only
INVALID_INPUT = -1

INF = 1e20  # a bound with |value| >= INF is absent (so are +-inf)
EPS = float(np.finfo(float).eps)
FEAS_TOL = 256.0 * EPS
DEP_TOL = 1024.0 * EPS
PD_TOL = 16.0 * EPS


@dataclass(frozen=True)
class QPProblem:
    H: np.ndarray    # (n, n) symmetric positive definite (lower triangle read)
    g: np.ndarray    # (n,)
    A: np.ndarray    # (m, n)
    lbA: np.ndarray  # (m,)
    ubA: np.ndarray  # (m,)
    lb: np.ndarray   # (n,)
    ub: np.ndarray   # (n,)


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


def solve_qp(problem: QPProblem, warm_start: WorkingSet | None = None,
             max_iterations: int = 1000) -> QPResult:
    """Solve the QP; see c_runtime/qp.h (qp_solve)."""
    raise NotImplementedError  # implemented in the next commit


def solve_qcqp(problem: QPProblem, Lq: np.ndarray, cq: np.ndarray, r2: float,
               warm_start: WorkingSet | None = None, lam_start: float = 0.0,
               max_iterations: int = 1000, max_multiplier_steps: int = 20,
               tolerance: float = 1e-6) -> QCQPResult:
    """Solve the QCQP; see c_runtime/qcqp.h (qcqp_solve)."""
    raise NotImplementedError  # implemented in the next commit
