"""The forms of a campaign report (campaign.py): campaign.json, the summary table for the
terminal, and the figure campaign.png (the steady-state offsets, the worst constraint ratio
against the actuator lag, and the status distribution). The figure is drawn with matplotlib's object API on the Agg canvas, as
plots.py does: no display needed."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from attitude_nmpc.simulation.metrics import BOUNDED, VIOLATION_TOLERANCE

REPORT_FILE = "campaign.json"
FIGURE_FILE = "campaign.png"


def write_report(report: dict, out_dir) -> Path:
    path = Path(out_dir) / REPORT_FILE
    path.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return path


def _spread(p: dict | None, unit: str) -> str:
    if p is None:
        return "-"
    return (f"p5 {p['p5']:.3f}  p50 {p['p50']:.3f}  p95 {p['p95']:.3f}  max {p['max']:.3f} "
            f"{unit}")


def _lag_ms(seconds) -> str:
    return "-" if seconds is None else f"{1e3 * seconds:.3f} ms"


def _lag_margin_line(report: dict, lag: dict) -> list[str]:
    """With the lag drawn as a ratio of the modeled one: the lag margin."""
    configured = report["draws"].get("configured_lag_s")
    if configured is None:
        return []
    ratio = lag["largest_ratio_without_divergence"]
    first = lag["smallest_diverged_ratio"]
    return [f"  lag margin (largest true / modeled time constant with no divergence, modeled "
            f"{_lag_ms(configured)}): " + ("-" if ratio is None else f"{ratio:.3f}")
            + ("" if first is None else f" (smallest ratio of a diverged run: {first:.3f})")]


def _offset_axis_line(a: dict) -> list[str]:
    """Which axes the runs ended a hold off on (a run off on two axes counts on both)."""
    if not a["failed_by_reason"]["offset"]:
        return []
    by_axis = a["offset_failed_by_axis"]
    return [f"      off on roll {by_axis['phi']}, pitch {by_axis['theta']}, yaw "
            f"{by_axis['psi']} (runs)"]


def _lag_band_lines(a: dict) -> list[str]:
    """The failed runs per band of the drawn actuator lag, with and without the delay."""
    bands = a["failed_by_lag"]
    if bands is None:
        return []
    spans = []
    for band in bands:
        lo, hi = band["lag_s"]
        ratio = ("" if "ratio" not in band else
                 f" ({band['ratio'][0]:.2f}-{band['ratio'][1]:.2f}x the modeled)")
        spans.append(f"{1e3 * lo:.1f}-{1e3 * hi:.1f} ms{ratio}")
    width = max(len(span) for span in spans)

    def count(c: dict) -> str:
        return f"{c['failed']} / {c['runs']}"
    lines = ["  failed runs / runs by the true actuator lag:",
             f"    {'':{width}s}  {'with the delay':>14s}  {'without':>10s}"]
    lines += [f"    {span:{width}s}  {count(band['with_delay']):>14s}  "
              f"{count(band['without_delay']):>10s}" for span, band in zip(spans, bands)]
    return lines


def _run_list(indices: list[int], shown: int = 20) -> str:
    """ (runs 1, 5, ...): the first `shown` run indices (campaign.json has them all)."""
    if not indices:
        return ""
    more = f", ... {len(indices) - shown} more" if len(indices) > shown else ""
    return f" (runs {', '.join(map(str, indices[:shown]))}{more})"


def _group_lines(report: dict, a: dict) -> list[str]:
    """The summary of one group of runs (aggregate of campaign.py)."""
    worst = a["worst_constraint"]
    lag = a["actuator_lag"]
    failure = report["failure"]
    reasons = a["failed_by_reason"]
    lines = [
        f"  RUNS FAILED: {a['runs_failed']} / {a['runs']}" + _run_list(a["failed_runs"]),
        f"    diverged {reasons['diverged']}, beyond {failure['limit_ratio']:g}x a limit "
        f"{reasons['limit']}, a hold ended more than {failure['offset_deg']:g} deg off "
        f"{reasons['offset']} (a run may have several)",
        *_offset_axis_line(a),
        f"  runs diverged (|phi| or |theta| > {report['divergence_angle_deg']:g} deg, or "
        f"stopped): {a['runs_diverged']} / {a['runs']}"
        + _run_list(a["diverged_runs"]),
        "    of which with the input delay {with_delay[diverged]} / {with_delay[runs]}, "
        "without {without_delay[diverged]} / {without_delay[runs]}".format(
            **a["diverged_by_delay"]),
        f"  largest actuator lag with no divergence: {_lag_ms(lag['largest_without_divergence_s'])}"
        + ("" if lag["smallest_diverged_s"] is None else
           f" (smallest lag of a diverged run: {_lag_ms(lag['smallest_diverged_s'])})"),
        *_lag_margin_line(report, lag),
        *_lag_band_lines(a),
        "  steady-state offset per run (largest |mean error| over the last "
        f"{report['draws']['offset_window_s']:g} s of a hold of at least "
        f"{report['draws']['offset_min_hold_s']:g} s): "
        + _spread(a["steady_state_offset_deg"], "deg"),
        "  worst constraint ratio on the true plant: "
        + ("-" if worst is None else
           f"{worst['ratio']:.6f} ({worst['bound']}, run {worst['run']})"),
        f"  constraint violations on the true plant (relative tolerance "
        f"{VIOLATION_TOLERANCE:g}):",
        f"    {'bound':10s}{'runs':>8s}{'steps':>10s}{'max |value| / bound':>22s}",
    ]
    for bound in BOUNDED:
        v = a["constraint_violations"][bound]
        ratio = "-" if v["max_ratio"] is None else f"{v['max_ratio']:.6f}"
        lines.append(f"    {bound:10s}{v['runs']:8d}{v['steps']:10d}{ratio:>22s}")
    lines.append(f"  status distribution over {a['steps']} steps:")
    lines.append(f"    {'code':>6s}{'steps':>10s}{'share':>9s}{'runs':>7s}  meaning")
    for code, s in a["status_distribution"].items():
        lines.append(f"    {code:>6s}{s['steps']:10d}{100 * s['fraction']:8.2f}%"
                     f"{s['runs']:7d}  {s['message']}")
    lines.append("  RMS error per run, roll and pitch: " + _spread(a["rms_tilt_error_deg"], "deg"))
    lines.append("  RMS error per run, yaw:            " + _spread(a["rms_yaw_error_deg"], "deg"))
    for axis, spread in a.get("settled_rms_deg", {}).items():
        lines.append(f"  settled RMS per run (second half of each hold), {axis:5s} "
                     + _spread(spread, "deg"))
    motors = a.get("motor_saturated_share")
    if motors is not None:
        lines.append("  motors M1-M4 saturated, mean share of the ticks: "
                     + " / ".join(f"{100 * v:.2f}" for v in motors["mean"]) + " %; largest "
                     "motor per run: " + _spread(motors["largest_motor"], ""))
    return lines


def summary_table(report: dict) -> str:
    draws = report["draws"]
    bound = ", ".join(f"{d:g}" for d in draws["disturbance_max"])
    factor = draws["overload_factor"]
    lines = [
        f"campaign: {report['runs']} runs x {report['steps']} steps, {report['config']} "
        f"({report['controller']}, {report['precision']}), seed {report['seed']}",
        f"  actuator lag {1e3 * draws['actuator_lag_s'][0]:g}.."
        f"{1e3 * draws['actuator_lag_s'][1]:g} ms"
        + ("" if draws.get("configured_lag_s") is None else
           f" ({draws['actuator_lag_s'][0] / draws['configured_lag_s']:g}.."
           f"{draws['actuator_lag_s'][1] / draws['configured_lag_s']:g} x the modeled "
           f"{1e3 * draws['configured_lag_s']:g} ms)")
        + f", disturbance within +-[{bound}] N m, "
        f"delay {'compensated' if report['delay_compensation'] else 'not modeled'}"
        + ("" if report.get("plant", "torque") == "torque" else
           f", motor-level plant (time constant "
           f"{1e3 * report['plant']['motors']['time_constant']:g} ms)"),
        "runs with the disturbance within its bound:",
        *_group_lines(report, report["aggregate"]),
    ]
    if report["aggregate_overload"] is not None:
        lines += [f"overload runs, the disturbance at {factor:g}x its bound on every axis "
                  f"(share {draws['overload_share']:g}):",
                  *_group_lines(report, report["aggregate_overload"])]
    return "\n".join(lines)


def write_figure(report: dict, out_dir) -> Path:
    """Three panels: the steady-state offset per run (the overload runs apart), the worst
    constraint ratio per run against its actuator lag (diverged runs marked), the status
    distribution of the runs within the bound."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    runs = report["runs_detail"]
    a = report["aggregate"]
    overload = report["aggregate_overload"]
    fig = Figure(figsize=(14.0, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    left, middle, right = fig.subplots(1, 3, width_ratios=(3, 3, 2))
    title = (f"{report['config']}: {report['runs']} runs x {report['steps']} steps, "
             f"seed {report['seed']} ({a['runs_diverged']} of {a['runs']} diverged")
    if overload is not None:
        title += (f"; at {report['draws']['overload_factor']:g}x the disturbance bound "
                  f"{overload['runs_diverged']} of {overload['runs']}")
    fig.suptitle(title + ")")

    # (label, colour, colour of its diverged runs, runs)
    groups = [("within the bound", "tab:blue", "tab:red",
               [r for r in runs if not r["overload"]]),
              ("overload", "tab:orange", "tab:purple", [r for r in runs if r["overload"]])]
    offsets = np.array([r["max_steady_state_offset_deg"] for r in runs
                        if r["max_steady_state_offset_deg"] is not None
                        and np.isfinite(r["max_steady_state_offset_deg"])])
    # Log-spaced bins when the runs span decades (diverged runs next to tiny offsets).
    positive = offsets[offsets > 0]
    wide = positive.size > 1 and positive.max() / positive.min() > 20
    bins = (np.geomspace(positive.min(), positive.max(), 30) if wide else
            np.histogram_bin_edges(offsets, bins="auto") if offsets.size else 10)
    for label, color, _, members in groups:
        values = [r["max_steady_state_offset_deg"] for r in members
                  if r["max_steady_state_offset_deg"] is not None
                  and np.isfinite(r["max_steady_state_offset_deg"])]
        if values:
            left.hist(np.clip(values, bins[0], None) if wide else values, bins=bins,
                      color=color, alpha=0.7, edgecolor="white", label=label)
    if wide:
        left.set_xscale("log")
    if offsets.size:
        left.legend()
    left.set_xlabel("steady-state offset per run, largest axis [deg]")
    left.set_ylabel("runs")
    left.grid(True, linewidth=0.3)

    for label, color, diverged_color, members in groups:
        rated = [r for r in members if r["worst_constraint"] is not None]
        for diverged, marker in ((False, "o"), (True, "x")):
            chosen = [r for r in rated if r["diverged"] == diverged]
            if chosen:
                middle.scatter([1e3 * r["parameters"]["actuator_lag"] for r in chosen],
                               [r["worst_constraint"]["ratio"] for r in chosen], s=12,
                               marker=marker, color=diverged_color if diverged else color,
                               label=f"{label}, diverged" if diverged else label)
    middle.axhline(1.0, color="black", linewidth=0.8)
    middle.set_yscale("log")
    middle.set_xlabel("actuator lag time constant [ms]")
    middle.set_ylabel("worst |value| / bound on the true plant")
    middle.legend(fontsize=8)
    middle.grid(True, linewidth=0.3)

    codes = list(a["status_distribution"])
    shares = [100 * a["status_distribution"][c]["fraction"] for c in codes]
    bars = right.bar(codes, shares, color="tab:gray")
    for bar, share in zip(bars, shares):
        right.annotate(f"{share:.2f} %", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                       ha="center", va="bottom", fontsize=8)
    right.set_xlabel("status code (0 certified, > 0 a fallback)")
    right.set_ylabel("steps [%]")
    right.set_ylim(0, 105)
    right.grid(True, axis="y", linewidth=0.3)
    path = Path(out_dir) / FIGURE_FILE
    fig.savefig(path, dpi=120)
    return path
