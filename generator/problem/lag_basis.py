"""The lag's QP in better coordinates: its Hessian factored in the applied torques, not in the
commands (docs/method.md §12.4).

With the lag, the condensed Hessian H in the scaled commands z is stiff (cond 4e6 to 4e7): its
small eigenvalues belong to command sequences that alternate from stage to stage, which the
lag filters out of the state, its large ones to the terminal weight. In float, H's own
rounding (eps ||H||) is then of the size of its smallest eigenvalue. In the applied torques
the same QP is well conditioned: the lag's exact discretization, tau_{k+1} = a tau_k +
(1 - a) u_k (a = exp(-delta / T) per axis), gives with v_k = tau_{k+1} / u_max

    z_k = (v_k - a v_{k-1}) / (1 - a),   that is z = M v + (a term in tau_0),

and v scaled by D (the inverse square roots of the diagonal of M'HM at the level, resting
linearization: Jacobi) makes the variable change z = T w, T = M D, under which
H_w = T'HT has condition numbers near 1e4 (crazyflie.toml, both gains of §12.6). The QP
stays in z (its box, rows, working sets and multipliers unchanged): the solver factors H_w,
formed from the condensing's columns in w, and works with J = T U_w^-T (H_w = U_w U_w',
factored in reversed order so that J' is upper triangular)
(c_runtime/qp/qp.h, "A change of variables"). T is block lower bidiagonal: w_m enters z_m
(T_mm = D_m / (1 - a)) and z_{m+1} (T_{m+1,m} = -a D_m / (1 - a)), and nothing else.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from attitude_nmpc.problem.model import NU
from attitude_nmpc.problem.subproblem import linearize


@dataclass(frozen=True)
class LagBasis:
    """z = T w for the lag's QP of N stages (nz = 3N)."""

    T: np.ndarray  # (nz, nz)
    diagonal: np.ndarray  # (nz,) T_mm: w_m's weight in z_m
    subdiagonal: np.ndarray  # (nz - 3,) T_{m+1,m}: w_m's weight in z_{m+1}, stages 0..N-2
    input_hessian: np.ndarray  # (nz, nz) T' blkdiag(2 U R U) T: the torque weight in w


def command_map(lag_factor: np.ndarray, N: int) -> np.ndarray:
    """M of z = M v + (tau_0's term): M_kk = 1 / (1 - a), M_{k,k-1} = -a / (1 - a)."""
    a = np.asarray(lag_factor, dtype=float)
    nz = NU * N
    M = np.zeros((nz, nz))
    for k in range(N):
        M[NU * k:NU * (k + 1), NU * k:NU * (k + 1)] = np.diag(1.0 / (1.0 - a))
        if k > 0:
            M[NU * k:NU * (k + 1), NU * (k - 1):NU * k] = np.diag(-a / (1.0 - a))
    return M


def lag_basis(lag_factor: np.ndarray, N: int, nominal_H: np.ndarray,
              input_hessian: np.ndarray) -> LagBasis:
    """The basis for the lag factors a (per axis), from the condensed Hessian nominal_H in z
    of a nominal linearization (the level rest state: Jacobi scaling of M'HM) and the
    torque weight's block 2 U R U (input_hessian)."""
    M = command_map(lag_factor, N)
    scale = 1.0 / np.sqrt(np.diag(M.T @ nominal_H @ M))
    T = M * scale[None, :]
    nz = NU * N
    diagonal = np.array([T[i, i] for i in range(nz)])
    subdiagonal = np.array([T[i + NU, i] for i in range(nz - NU)])
    R_blocks = np.kron(np.eye(N), input_hessian)
    return LagBasis(T=T, diagonal=diagonal, subdiagonal=subdiagonal,
                    input_hessian=T.T @ R_blocks @ T)


def for_controller(config, model, data) -> LagBasis:
    """The basis of a controller with an [actuator] table: a from its time constants, the
    nominal Hessian of the level rest state (subproblem.linearize, literal sums)."""
    N, nx = data.N, data.nx
    zeros = np.zeros(NU)
    literal = replace(data, lag_kernels=None, basis=None)
    nominal = linearize(model, literal, np.zeros(nx), np.zeros((N, NU)),
                        None if config.disturbance is None else zeros, zeros)
    U = np.diag(data.u_max)
    return lag_basis(config.actuator.sample_factor(config.controller.sample_time), N,
                     nominal.H, 2.0 * U @ data.R @ U)
