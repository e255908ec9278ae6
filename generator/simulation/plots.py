"""Figures of a closed-loop run, like Figs. 1-4 of the paper, and the Table-2 timing text.

Figures are drawn with matplotlib's object API on the Agg canvas (no pyplot, no global
backend switch), so they can be made on machines without a display.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, MaxNLocator

from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import Trajectory
from attitude_nmpc.config import Config
from attitude_nmpc.simulation.metrics import timing_table

TIMING_FILE = "timing.txt"
AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")  # phi, theta, psi as in Fig. 1
LIMIT_STYLE = dict(color="black", linestyle="--", linewidth=0.8)
STATUS_COLORS = {statuses.CERTIFIED: "tab:green", statuses.FALLBACK_SHIFTED: "tab:orange",
                 statuses.FALLBACK_LAW: "tab:red", statuses.FALLBACK_UNCERTIFIED: "tab:purple"}


def _figure(rows: int, title: str) -> tuple[Figure, list]:
    fig = Figure(figsize=(8.0, 2.2 * rows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle(title)
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, linewidth=0.3)
    return fig, list(axes)


def _legend(ax):
    """Outside the axes, on the right, so that it never hides a curve."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")


def _limits(ax, bound: float, label: str):
    ax.axhline(bound, **LIMIT_STYLE, label=label)
    ax.axhline(-bound, **LIMIT_STYLE)


def _title(trajectory: Trajectory, what: str) -> str:
    return f"{what}: {trajectory.controller} on {trajectory.scenario} ({trajectory.config_name})"


def _axes_figure(tr: Trajectory, what: str, names, unit: str, bounds, draw) -> Figure:
    """One panel per axis: draw(ax, i, name) plots its curves, bounds[i] (None: no bound)
    is drawn at +-bound, and the axis is labelled in unit."""
    fig, axes = _figure(3, _title(tr, what))
    for i, (ax, name) in enumerate(zip(axes, names)):
        draw(ax, i, name)
        if bounds[i] is not None:
            _limits(ax, bounds[i], f"\u00b1{bounds[i]:g} {unit}")
        ax.set_ylabel(f"{name} [{unit}]")
        _legend(ax)
    return fig


def angles_figure(tr: Trajectory, config: Config) -> Figure:
    """Fig. 1: the angles against their piecewise-constant references (phi and theta
    bounded by (4))."""
    def draw(ax, i, name):
        ax.plot(tr.t, np.degrees(tr.eta_d[:, i]), drawstyle="steps-post", linewidth=0.8,
                color=AXIS_COLORS[i], alpha=0.6, label=f"{name}_d")
        ax.plot(tr.t, np.degrees(tr.eta[:, i]), linewidth=1.8, color=AXIS_COLORS[i],
                label=name)
    limit = config.constraints.angle_max_deg
    return _axes_figure(tr, "Angle tracking", ("phi", "theta", "psi"), "deg",
                        (limit, limit, None), draw)


def eps_figure(tr: Trajectory, config: Config) -> Figure:
    """Fig. 2: the terminal radius eps of (33)."""
    fig, (ax,) = _figure(1, _title(tr, "Terminal set radius eps (33)"))
    ax.plot(tr.t, tr.eps, drawstyle="steps-post", color="tab:purple")
    ax.set_ylabel("eps")
    ax.set_ylim(bottom=min(0.0, float(np.min(tr.eps))))
    return fig


def rates_figure(tr: Trajectory, config: Config) -> Figure:
    """Fig. 3: the body rates; omega_x and omega_y are bounded by (4)."""
    def draw(ax, i, name):
        ax.plot(tr.t, tr.omega[:, i], color=AXIS_COLORS[i], linewidth=1.0, label=name)
    bound = config.constraints.rate_max
    return _axes_figure(tr, "Angular velocities", ("omega_x", "omega_y", "omega_z"), "rad/s",
                        (bound, bound, None), draw)


def torques_figure(tr: Trajectory, config: Config) -> Figure:
    """Fig. 4: the applied torques (held over each sample) with the bounds (5)."""
    def draw(ax, i, name):
        ax.plot(tr.t, tr.u[:, i], drawstyle="steps-post", color=AXIS_COLORS[i],
                linewidth=1.0, label=name)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    return _axes_figure(tr, "Torques", ("u_phi", "u_theta", "u_psi"), "N m",
                        tuple(config.constraints.torque_max), draw)


def _log_tick(value: float, _position) -> str:
    """Plain numbers at 1, 2 and 5 times a power of ten, nothing at the other log ticks."""
    mantissa = value / 10 ** math.floor(math.log10(value) + 1e-9)
    return f"{value:g}" if any(abs(mantissa - m) < 1e-6 for m in (1, 2, 5)) else ""


def _status_name(code: int) -> str:
    names = {s.code: s.c_name for s in statuses.STATUSES}
    return names.get(code, "UNKNOWN")


def solver_figure(tr: Trajectory, config: Config) -> Figure:
    """Status, subproblems and solve time per step (what Table 2 summarizes)."""
    fig, axes = _figure(3, _title(tr, "Controller"))
    codes = sorted(set(tr.status.tolist()))
    for code in codes:
        steps = tr.status == code
        axes[0].scatter(tr.t[steps], tr.status[steps], s=4,
                        color=STATUS_COLORS.get(code, "black"),
                        label=f"{code} {_status_name(code)}: {int(steps.sum())}")
    axes[0].set_ylabel("status")
    known = sorted(set(codes) | {s.code for s in statuses.STATUSES})
    axes[0].set_yticks(known)
    axes[0].set_ylim(min(known) - 0.5, max(known) + 0.5)
    _legend(axes[0])
    axes[1].plot(tr.t, tr.solves, drawstyle="steps-post", color="tab:gray", linewidth=0.8)
    axes[1].set_ylabel("solves per step")
    axes[1].set_ylim(-0.2, max(1, int(np.max(tr.solves))) + 0.5)
    axes[1].yaxis.set_major_locator(MaxNLocator(integer=True))
    axes[2].plot(tr.t, tr.solve_us / 1000.0, color="tab:brown", linewidth=0.8)
    axes[2].axhline(1000.0 * config.controller.sample_time, **LIMIT_STYLE,
                    label=f"sample time {1000.0 * config.controller.sample_time:g} ms")
    axes[2].set_ylabel("solve time [ms]")
    axes[2].set_yscale("log")  # spans microseconds (C) to tens of milliseconds (IPOPT)
    axes[2].yaxis.set_major_formatter(FuncFormatter(_log_tick))
    axes[2].yaxis.set_minor_formatter(FuncFormatter(_log_tick))
    _legend(axes[2])
    return fig


FIGURES = (
    ("fig1_angles.png", angles_figure),
    ("fig2_eps.png", eps_figure),
    ("fig3_rates.png", rates_figure),
    ("fig4_torques.png", torques_figure),
    ("fig5_controller.png", solver_figure),
)


def write_figures(trajectory: Trajectory, config: Config, metrics: dict, out_dir) -> list[Path]:
    """Write the PNG figures and timing.txt into out_dir; returns the paths written."""
    out_dir = Path(out_dir)
    written = []
    for filename, make in FIGURES:
        path = out_dir / filename
        make(trajectory, config).savefig(path, dpi=110)
        written.append(path)
    timing = out_dir / TIMING_FILE
    timing.write_text(timing_table(metrics) + "\n", encoding="utf-8")
    written.append(timing)
    return written

