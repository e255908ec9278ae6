"""trajectory.csv: the per-step contract of a closed-loop run (issue 3).

Columns, in this order: the true state at t (angles and Euler-angle rates, rad and rad/s),
the torque applied from t (N m), the set point at t (rad), eps (33) at t, the controller
status and its solve time (microseconds); then, when the controller estimates a disturbance
torque (a [disturbance] table), its estimate d_hat (N m): d_phi, d_theta, d_psi. Floats are
written with repr, which round-trips exactly; status is an integer.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from attitude_nmpc.simulation.closed_loop import Trajectory

TRAJECTORY_FILE = "trajectory.csv"
COLUMNS = ("t", "phi", "theta", "psi", "dphi", "dtheta", "dpsi", "u_phi", "u_theta", "u_psi",
           "phi_d", "theta_d", "psi_d", "eps", "status", "solve_us")
DISTURBANCE_COLUMNS = ("d_phi", "d_theta", "d_psi")  # the estimate d_hat, N m, if reported


def columns_of(trajectory: Trajectory) -> tuple[str, ...]:
    """The columns of this trajectory's CSV: COLUMNS, and the estimate if it has one."""
    return COLUMNS + (DISTURBANCE_COLUMNS if "disturbance" in trajectory.details else ())


class TrajectoryFormatError(ValueError):
    """A trajectory.csv that does not follow the contract, with the file and line."""

    def __init__(self, path, line: int | None, reason: str):
        where = f"{path}:{line}" if line is not None else str(path)
        super().__init__(f"{where}: {reason}")


def trajectory_table(trajectory: Trajectory) -> dict[str, np.ndarray]:
    """The CSV columns of a trajectory, by name."""
    tr = trajectory
    parts = [tr.t, tr.eta, tr.eta_dot, tr.u, tr.eta_d, tr.eps, tr.status, tr.solve_us]
    if "disturbance" in tr.details:
        parts.append(tr.details["disturbance"])
    data = np.column_stack(parts)
    return {name: data[:, i] for i, name in enumerate(columns_of(tr))}


def write_trajectory(trajectory: Trajectory, path) -> Path:
    """Write trajectory.csv (path: the file, or a directory to put it in)."""
    path = Path(path)
    if path.is_dir():
        path = path / TRAJECTORY_FILE
    table = trajectory_table(trajectory)
    names = columns_of(trajectory)
    columns = [table[name].tolist() for name in names]
    status_index = COLUMNS.index("status")
    lines = [",".join(names)]
    for row in zip(*columns):
        lines.append(",".join(str(int(v)) if i == status_index else repr(float(v))
                              for i, v in enumerate(row)))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_trajectory(path) -> dict[str, np.ndarray]:
    """Read a trajectory.csv back: one float array per column (status as int)."""
    path = Path(path)
    if path.is_dir():
        path = path / TRAJECTORY_FILE
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise TrajectoryFormatError(path, None, f"cannot read the file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise TrajectoryFormatError(path, None, "not a UTF-8 text file") from None
    header = tuple(lines[0].split(",")) if lines else ()
    if header not in (COLUMNS, COLUMNS + DISTURBANCE_COLUMNS):
        raise TrajectoryFormatError(path, 1, f"expected the header {','.join(COLUMNS)} "
                                    f"(with {','.join(DISTURBANCE_COLUMNS)} at its end or not)")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        fields = line.split(",")
        if len(fields) != len(header):
            raise TrajectoryFormatError(path, n, f"expected {len(header)} values, got "
                                        f"{len(fields)}")
        try:
            values = [float(f) for f in fields]
        except ValueError:
            raise TrajectoryFormatError(path, n, "a value is not a number") from None
        if not all(math.isfinite(v) for v in values):
            raise TrajectoryFormatError(path, n, "a value is not finite")
        rows.append(values)
    if not rows:
        raise TrajectoryFormatError(path, 2, "no steps after the header")
    data = np.array(rows)
    table = {name: data[:, i] for i, name in enumerate(header)}
    table["status"] = table["status"].astype(int)
    return table
