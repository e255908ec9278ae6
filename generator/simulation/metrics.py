"""metrics.json: the summary numbers of a closed-loop run (issue 3), and its text forms.

Constraint checks are made on the true plant state at the sample instants and on the torque
actually applied. A step counts as a violation of a bound b when |value| > b (1 + tolerance),
with a relative tolerance of 1e-6 by default: far above double round-off and the plant
integrator's error (below 1e-10 per sample, plant.py), far below anything physical (1e-6 of
5 deg is 5e-6 deg). Solver-tolerance overshoots such as IPOPT's (docs/method.md §6 item 9:
4e-6 on phi, 6e-6 on u_psi) are therefore counted; `max_constraint_ratio` (max |value| /
bound, raw, without tolerance) shows how large every overshoot is.

Angle errors are eta - eta_d with the yaw wrapped to +-180 deg: every controller turns the
short way (generator/controllers/heading.py; the firmware's PID does too) and is not charged
a full turn. The settled RMS error (`settled_rms_angle_error_deg`) leaves out the
transients: per axis, the RMS of the angle error over the second half of every hold (a run
of steps with the same set point). On the motor-level plant, `motor_saturated_share` is each
motor's share of the firmware's ticks at which its command was at 0 or at full thrust
(`motors` has the two apart).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import Trajectory
from attitude_nmpc.config import Config

METRICS_FILE = "metrics.json"
VIOLATION_TOLERANCE = 1e-6
BOUNDED = ("phi", "theta", "omega_x", "omega_y", "u_phi", "u_theta", "u_psi")
REQUIRED_KEYS = ("steps", "rms_angle_error_deg", "max_abs_angle_deg", "max_abs_rate",
                 "max_torque_ratio", "constraint_violations", "status_counts",
                 "certified_steps", "solves_per_step", "solve_us")
FINAL_WINDOW = 0.5  # s: the mean angle error over the run's last FINAL_WINDOW (the offset)
PAPER_TABLE2_MS = {"mean": 54.0, "min": 30.9, "max": 93.7, "std": 10.0}  # Table 2, 1500 steps


class MetricsFormatError(ValueError):
    """A metrics.json that cannot be read or lacks keys of the contract."""


def _statistics(values: np.ndarray) -> dict:
    values = np.asarray(values, dtype=float)
    return {"mean": float(np.mean(values)), "median": float(np.median(values)),
            "min": float(np.min(values)), "max": float(np.max(values)),
            "std": float(np.std(values))}


def constraint_ratios(trajectory: Trajectory, config: Config) -> dict[str, np.ndarray]:
    """|value| / bound per step for every bound of (4)-(5)."""
    cons = config.constraints
    tr = trajectory
    return {
        "phi": np.abs(tr.eta[:, 0]) / cons.angle_max,
        "theta": np.abs(tr.eta[:, 1]) / cons.angle_max,
        "omega_x": np.abs(tr.omega[:, 0]) / cons.rate_max,
        "omega_y": np.abs(tr.omega[:, 1]) / cons.rate_max,
        "u_phi": np.abs(tr.u[:, 0]) / cons.torque_max[0],
        "u_theta": np.abs(tr.u[:, 1]) / cons.torque_max[1],
        "u_psi": np.abs(tr.u[:, 2]) / cons.torque_max[2],
    }


def angle_error(tr: Trajectory) -> np.ndarray:
    """rad, eta - eta_d per step, the yaw wrapped to [-pi, pi) (module docstring); a yaw
    error within half a turn is kept bit for bit (adding and removing pi would round it)."""
    error = tr.eta - tr.eta_d
    yaw = error[:, 2]
    far = np.abs(yaw) >= math.pi
    yaw[far] = (yaw[far] + math.pi) % (2 * math.pi) - math.pi
    return error


def compute_metrics(trajectory: Trajectory, config: Config,
                    tolerance: float = VIOLATION_TOLERANCE) -> dict:
    tr = trajectory
    error = angle_error(tr)
    ratios = constraint_ratios(tr, config)
    codes, counts = np.unique(tr.status, return_counts=True)
    observed = dict(zip(codes.tolist(), counts.tolist()))
    all_codes = sorted(set(s.code for s in statuses.STATUSES) | set(observed))
    certified = observed.get(statuses.CERTIFIED, 0)
    return {
        "controller": tr.controller,
        "config": tr.config_name,
        "scenario": tr.scenario,
        "sample_time": tr.sample_time,
        "plant": tr.plant_options.as_dict(),
        "steps": tr.steps,
        "rms_angle_error_deg": np.degrees(np.sqrt(np.mean(error**2, axis=0))).tolist(),
        "final_mean_error_deg": np.degrees(np.mean(error[-_final_steps(tr):], axis=0)).tolist(),
        "max_abs_angle_deg": np.degrees(np.max(np.abs(tr.eta[:, :2]), axis=0)).tolist(),
        "max_abs_rate": np.max(np.abs(tr.omega[:, :2]), axis=0).tolist(),
        "max_torque_ratio": [float(ratios[k].max()) for k in ("u_phi", "u_theta", "u_psi")],
        "constraint_violations": {k: int(np.sum(r > 1 + tolerance)) for k, r in ratios.items()},
        "constraint_tolerance": tolerance,
        "max_constraint_ratio": {k: float(r.max()) for k, r in ratios.items()},
        "status_counts": {str(c): {"count": int(observed.get(c, 0)),
                                   "message": statuses.status_message(c)} for c in all_codes},
        "certified_steps": int(certified),
        "certified_fraction": certified / tr.steps,
        "solves_per_step": {"mean": float(np.mean(tr.solves)), "max": int(np.max(tr.solves))},
        "solve_us": _statistics(tr.solve_us),
        "settled_rms_angle_error_deg": settled_rms_error_deg(tr),
        **_rti_guarantees(tr),
        **_motor_metrics(tr),
    }


def settled_rms_error_deg(tr: Trajectory) -> list[float]:
    """deg per axis: the RMS error over the second half of each hold (module docstring)."""
    changes = np.flatnonzero(np.any(np.diff(tr.eta_d, axis=0) != 0, axis=1)) + 1
    starts = [0, *changes.tolist()]
    ends = [*changes.tolist(), tr.steps]
    rows = np.concatenate([np.arange((a + b) // 2, b) for a, b in zip(starts, ends)])
    error = angle_error(tr)[rows]
    return np.degrees(np.sqrt(np.mean(error**2, axis=0))).tolist()


def _motor_metrics(tr: Trajectory) -> dict:
    """The motor-level plant's figures (none on the body-torque plant)."""
    if not tr.motors:
        return {}
    ticks = tr.steps * int(tr.motors["ticks"])
    low = np.sum(tr.motors["saturated_low"], axis=0) / ticks
    high = np.sum(tr.motors["saturated_high"], axis=0) / ticks
    return {
        "motor_saturated_share": (low + high).tolist(),
        "motors": {"time_constant": tr.motor_options.time_constant,
                   "ticks_per_sample": int(tr.motors["ticks"]),
                   "saturated_low_share": low.tolist(), "saturated_high_share": high.tolist(),
                   "max_thrust": np.max(tr.motors["thrust"], axis=0).tolist(),
                   "min_thrust": np.min(tr.motors["thrust"], axis=0).tolist()},
    }


def _final_steps(tr: Trajectory) -> int:
    """The steps of the last FINAL_WINDOW seconds (all of a shorter run)."""
    return min(tr.steps, max(1, round(FINAL_WINDOW / tr.sample_time)))


def _rti_guarantees(tr: Trajectory) -> dict:
    """What the RTI controllers report of their guarantees, where they report it: the steps
    whose certified plan cost more than the shifted candidate (the suboptimal-MPC decrease
    failed), and the largest slacks of the exact-penalty subproblem."""
    out = {}
    if "disturbance" in tr.details:  # the estimate d_hat at the last step, N m
        out["final_disturbance"] = [float(v) for v in tr.details["disturbance"][-1]]
    if "cost_decrease_failed" in tr.details:
        out["cost_decrease_failures"] = int(np.nansum(tr.details["cost_decrease_failed"]))
    for key in ("state_slack", "terminal_slack"):
        if key in tr.details:
            out[f"max_{key}"] = float(np.nanmax(tr.details[key]))
    return out


def write_metrics(metrics: dict, path) -> Path:
    """Write metrics.json (path: the file, or a directory to put it in)."""
    path = Path(path)
    if path.is_dir():
        path = path / METRICS_FILE
    path.write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    return path


def read_metrics(path) -> dict:
    path = Path(path)
    if path.is_dir():
        path = path / METRICS_FILE
    try:
        metrics = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise MetricsFormatError(f"{path}: cannot read the file: {exc.strerror}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MetricsFormatError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(metrics, dict):
        raise MetricsFormatError(f"{path}: expected a JSON object")
    missing = [k for k in REQUIRED_KEYS if k not in metrics]
    if missing:
        raise MetricsFormatError(f"{path}: missing key(s) {', '.join(missing)}")
    return metrics


def _triple(values, digits=3) -> str:
    return " / ".join(f"{v:.{digits}f}" for v in values)


def timing_table(metrics: dict) -> str:
    """The run's solve time per step next to the paper's Table 2 (ms)."""
    ms = {k: v / 1000.0 for k, v in metrics["solve_us"].items()}
    header = f"{'':24s}{'Mean':>9s}{'Min':>9s}{'Max':>9s}{'Std':>9s}{'Median':>9s}"

    def row(label, values):
        return label.ljust(24) + "".join(
            f"{values[k]:9.3f}" if k in values else f"{'-':>9s}"
            for k in ("mean", "min", "max", "std", "median"))

    return "\n".join([
        f"Computing time per step [ms], {metrics['steps']} steps, controller "
        f"{metrics.get('controller', '?')} (cf. Table 2 of the paper)",
        header,
        row("this run", ms),
        row("paper (Python + IPOPT)", PAPER_TABLE2_MS),
    ])


def summary(metrics: dict) -> str:
    """A few lines for the terminal."""
    m = metrics
    violations = {k: n for k, n in m["constraint_violations"].items() if n}
    ratios = m.get("max_constraint_ratio", {})
    statuses_seen = ", ".join(f"{code}: {s['count']} ({s['message']})"
                              for code, s in m["status_counts"].items() if s["count"])
    lines = [
        f"{m.get('controller', '?')} on {m.get('scenario', '?')} ({m.get('config', '?')}), "
        f"{m['steps']} steps",
        f"  RMS angle error phi/theta/psi: {_triple(m['rms_angle_error_deg'])} deg",
        *([f"  settled RMS (second half of each hold, yaw wrapped) phi/theta/psi: "
           f"{_triple(m['settled_rms_angle_error_deg'])} deg"]
          if "settled_rms_angle_error_deg" in m else []),
        *([f"  motors M1-M4 saturated (command at 0 or full thrust): "
           + " / ".join(f"{100 * v:.2f}" for v in m["motor_saturated_share"])
           + f" % of the ticks (time constant {1e3 * m['motors']['time_constant']:g} ms)"]
          if "motor_saturated_share" in m else []),
        *([f"  mean angle error over the last {FINAL_WINDOW:g} s phi/theta/psi: "
           + " / ".join(f"{v:.2e}" for v in m["final_mean_error_deg"]) + " deg"]
          if "final_mean_error_deg" in m else []),
        *(["  disturbance estimate at the end: "
           + " / ".join(f"{v:.4e}" for v in m["final_disturbance"]) + " N m"]
          if "final_disturbance" in m else []),
        f"  max |phi| / |theta|: {_triple(m['max_abs_angle_deg'])} deg, "
        f"max |omega_x| / |omega_y|: {_triple(m['max_abs_rate'])} rad/s",
        f"  max |u_i| / u_max,i: {_triple(m['max_torque_ratio'], 6)}",
        "  constraint violations: " + (
            ", ".join(f"{k}: {n} steps (max ratio {ratios.get(k, math.nan):.7f})"
                      for k, n in violations.items()) if violations else
            f"none (tolerance {m.get('constraint_tolerance', VIOLATION_TOLERANCE):g} relative)"),
        f"  status: {statuses_seen}",
        f"  certified steps: {m['certified_steps']} / {m['steps']}, solves per step (QPs or "
        f"NLPs): mean {m['solves_per_step']['mean']:.3f}, max {m['solves_per_step']['max']}",
        timing_table(m),
    ]
    return "\n".join(lines)
