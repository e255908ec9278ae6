"""`attitude-nmpc compare`: the differences between two runs written by `simulate --out`."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from attitude_nmpc.commands.outcome import EXIT_OK, error
from attitude_nmpc.simulation.metrics import MetricsFormatError, read_metrics
from attitude_nmpc.simulation.trajectory_io import COLUMNS, TrajectoryFormatError, read_trajectory

DESCRIPTION = """\
Compare two closed-loop runs (directories written by `attitude-nmpc simulate --out`): the RMS
and maximum differences of every trajectory.csv column, step by step (the common prefix if the
runs have different lengths), and the two metrics.json side by side."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("compare", help="compare two runs written by simulate --out",
                              description=DESCRIPTION)
    p.add_argument("run_a", metavar="RUN_A", help="first run directory (A)")
    p.add_argument("run_b", metavar="RUN_B", help="second run directory (B)")
    p.set_defaults(run=run)


def _load(directory: str):
    path = Path(directory)
    if not path.is_dir():
        raise ValueError(f"{directory}: not a run directory (no such directory)")
    return read_trajectory(path), read_metrics(path)


def _flatten(value, prefix="") -> dict:
    """Nested metrics as dotted keys: solve_us.mean, rms_angle_error_deg[0], ..."""
    if isinstance(value, dict):
        items = {}
        for key, item in value.items():
            items.update(_flatten(item, f"{prefix}.{key}" if prefix else str(key)))
        return items
    if isinstance(value, list):
        items = {}
        for i, item in enumerate(value):
            items.update(_flatten(item, f"{prefix}[{i}]"))
        return items
    return {prefix: value}


def _shown(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    return f"{value:.10g}"


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def trajectory_differences(a: dict, b: dict) -> tuple[int, list[tuple[str, float, float, float]]]:
    """Over the common steps: per column (name, RMS of b - a, max |b - a|, t of the max)."""
    n = min(len(a["t"]), len(b["t"]))
    rows = []
    for name in COLUMNS:
        diff = b[name][:n].astype(float) - a[name][:n].astype(float)
        k = int(np.argmax(np.abs(diff)))
        rows.append((name, float(np.sqrt(np.mean(diff**2))), float(abs(diff[k])),
                     float(a["t"][k])))
    return n, rows


def run(args) -> int:
    try:
        traj_a, metrics_a = _load(args.run_a)
        traj_b, metrics_b = _load(args.run_b)
    except (ValueError, TrajectoryFormatError, MetricsFormatError) as exc:
        return error("compare", str(exc))

    len_a, len_b = len(traj_a["t"]), len(traj_b["t"])
    n, rows = trajectory_differences(traj_a, traj_b)
    print(f"A = {args.run_a} ({len_a} steps), B = {args.run_b} ({len_b} steps)")
    if len_a != len_b:
        print(f"the runs have different lengths: comparing the first {n} steps only")
    print(f"\ntrajectory differences B - A over {n} steps")
    print(f"{'column':10s}{'RMS':>16s}{'max |B - A|':>16s}{'at t [s]':>12s}")
    for name, rms, largest, t in rows:
        print(f"{name:10s}{rms:16.6g}{largest:16.6g}{t:12.4g}")
    differing = int(np.sum(traj_a["status"][:n] != traj_b["status"][:n]))
    print(f"status differs at {differing} of {n} steps")

    # Status messages follow from the codes: leave them out of the table.
    flat_a = {k: v for k, v in _flatten(metrics_a).items() if not k.endswith(".message")}
    flat_b = {k: v for k, v in _flatten(metrics_b).items() if not k.endswith(".message")}
    keys = list(flat_a) + [k for k in flat_b if k not in flat_a]
    width = max(len(k) for k in keys)
    print("\nmetrics (each of its whole run)")
    print(f"{'key':{width}s}  {'A':>18s}  {'B':>18s}  {'B - A':>14s}")
    for key in keys:
        va, vb = flat_a.get(key), flat_b.get(key)
        delta = (f"{vb - va:14.6g}" if _is_number(va) and _is_number(vb)
                 and math.isfinite(vb - va) else "")
        print(f"{key:{width}s}  {_shown(va):>18s}  {_shown(vb):>18s}  {delta}")
    return EXIT_OK
