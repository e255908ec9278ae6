"""The forms of a campaign report (campaign.py): campaign.json, the summary table for the
terminal, and the figure campaign.png (the RMS error distribution, and the status
distribution). The figure is drawn with matplotlib's object API on the Agg canvas, as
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


def summary_table(report: dict) -> str:
    a = report["aggregate"]
    lines = [
        f"campaign: {report['runs']} runs x {report['steps']} steps, {report['config']} "
        f"({report['controller']}, {report['precision']}), seed {report['seed']}",
        f"  runs diverged (|phi| or |theta| > {report['divergence_angle_deg']:g} deg, or "
        f"stopped): {a['runs_diverged']} / {report['runs']}"
        + (f" (runs {', '.join(map(str, a['diverged_runs']))})" if a["diverged_runs"] else ""),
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
    return "\n".join(lines)


def write_figure(report: dict, out_dir) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    runs = report["runs_detail"]
    a = report["aggregate"]
    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2, width_ratios=(3, 2))
    fig.suptitle(f"{report['config']}: {report['runs']} runs x {report['steps']} steps, "
                 f"seed {report['seed']} ({a['runs_diverged']} diverged)")

    rms = np.array([r["rms_tilt_error_deg"] for r in runs if r["rms_tilt_error_deg"] is not None])
    diverged = np.array([r["rms_tilt_error_deg"] for r in runs
                         if r["diverged"] and r["rms_tilt_error_deg"] is not None])
    # Log-spaced bins when the runs span decades (diverged runs next to sub-degree ones).
    wide = rms.size and rms.min() > 0 and rms.max() / rms.min() > 20
    bins = (np.geomspace(rms.min(), rms.max(), 30) if wide else
            np.histogram_bin_edges(rms, bins="auto") if rms.size else 10)
    left.hist(rms, bins=bins, color="tab:blue", edgecolor="white", label="runs")
    if diverged.size:
        left.hist(diverged, bins=bins, color="tab:red", edgecolor="white", label="diverged")
        left.legend()
    if wide:
        left.set_xscale("log")
    left.set_xlabel("RMS roll/pitch error per run [deg]")
    left.set_ylabel("runs")
    left.grid(True, linewidth=0.3)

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
