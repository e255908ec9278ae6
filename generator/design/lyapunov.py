"""Lyapunov equations of axis-decoupled closed loops, solved axis by axis in exact scalar
arithmetic.

The CTC closed loop (29), its sampled form and the weights Q, R* (38) couple each axis'
angle and rate only, so P of (37) and of docs/method.md §7 is three 2 x 2 blocks. Solving each
block as a small linear system in Python floats (each operation correctly rounded) gives the
same bits on every CPU, where a LAPACK solve of the 6 x 6 equation changes its last bits with
the BLAS kernel. Those bits reach the generated C: CasADi's code generator shares a constant
between the roll and pitch blocks only when the two are equal to the last bit, so the
generated model's text would follow the CPU too.
"""
from __future__ import annotations

import numpy as np


def _solve(matrix: list[list[float]], rhs: list[float]) -> list[float]:
    """Gaussian elimination with partial pivoting, in Python floats."""
    n = len(rhs)
    a = [row[:] + [b] for row, b in zip(matrix, rhs)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(a[r][col]))
        if a[pivot][col] == 0.0:
            raise np.linalg.LinAlgError("the Lyapunov equation of an axis is singular")
        a[col], a[pivot] = a[pivot], a[col]
        for r in range(col + 1, n):
            f = a[r][col] / a[col][col]
            for c in range(col, n + 1):
                a[r][c] -= f * a[col][c]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        s = a[r][n]
        for c in range(r + 1, n):
            s -= a[r][c] * x[c]
        x[r] = s / a[r][r]
    return x


def _matmul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    n = len(a)
    return [[sum(a[i][k] * b[k][j] for k in range(n)) for j in range(n)] for i in range(n)]


def _transpose(a: list[list[float]]) -> list[list[float]]:
    return [list(row) for row in zip(*a)]


def _block_lyapunov(A: list[list[float]], W: list[list[float]], discrete: bool):
    """The symmetric P of A'P + PA + W = 0 (continuous) or A'PA - P + W = 0 (discrete) for
    one small block: the linear map is applied to each symmetric basis matrix, and the
    upper-triangle unknowns solved for."""
    n = len(A)
    unknowns = [(i, j) for i in range(n) for j in range(i, n)]
    At = _transpose(A)
    columns = []
    for i, j in unknowns:
        E = [[0.0] * n for _ in range(n)]
        E[i][j] = E[j][i] = 1.0
        if discrete:
            image = _matmul(_matmul(At, E), A)
            image = [[image[r][c] - E[r][c] for c in range(n)] for r in range(n)]
        else:
            left, right = _matmul(At, E), _matmul(E, A)
            image = [[left[r][c] + right[r][c] for c in range(n)] for r in range(n)]
        columns.append([image[r][c] for r, c in unknowns])
    matrix = [[columns[k][row] for k in range(len(unknowns))] for row in range(len(unknowns))]
    p = _solve(matrix, [-W[r][c] for r, c in unknowns])
    P = [[0.0] * n for _ in range(n)]
    for value, (i, j) in zip(p, unknowns):
        P[i][j] = P[j][i] = value
    return P


def axis_lyapunov(A: np.ndarray, W: np.ndarray, axes: int, discrete: bool) -> np.ndarray:
    """P of the Lyapunov equation for a state ordered by kind, then axis (x[k * axes + i]
    is the k-th quantity of axis i), with A and W coupling only the quantities of one axis.
    Raises ValueError when they couple two axes."""
    A, W = np.asarray(A, dtype=float), np.asarray(W, dtype=float)
    size = A.shape[0]
    kinds = size // axes
    P = np.zeros((size, size))
    for axis in range(axes):
        index = [k * axes + axis for k in range(kinds)]
        others = [i for i in range(size) if i not in index]
        if np.any(A[np.ix_(index, others)]) or np.any(A[np.ix_(others, index)]) or \
                np.any(W[np.ix_(index, others)]):
            raise ValueError("the Lyapunov equation couples two axes")
        block = _block_lyapunov([[float(A[r, c]) for c in index] for r in index],
                                [[float(W[r, c]) for c in index] for r in index], discrete)
        P[np.ix_(index, index)] = block
    return P
