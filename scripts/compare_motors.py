"""The NMPC against the Crazyflie firmware's PID on the motor-level plant (issue 26).

    python scripts/compare_motors.py [--config examples/crazyflie.toml]
        [--motor-time-constant 0.07] [--runs 200] [--workers 2] [--precision float]
        [--jumps-by-axis] [--out DIR]

For each controller (c-rti, the generated C NMPC in --precision, float by default as the
Cortex-M4F runs it, with the one-sample delay of the firmware
app's task on the plant when the configuration models it, input_delay_steps = 1; pid, the
firmware's PID in its own loop, no delay) it runs the paper, steps and jumps scenarios and a
campaign (`attitude-nmpc campaign --plant motors`, --delay-compensation for the NMPC), all on
the motor-level plant with the given motor time constant, and prints one Markdown table:
settled RMS per axis (second half of each hold, yaw wrapped; the campaign's median over the
runs), the largest angle and rate ratio |value| / limit on the true plant, the motors'
saturated share of the ticks (the largest of the four; the campaign's mean over the runs),
and whether the run diverged (the campaign's diverged runs). --jumps-by-axis adds `jumps`
with its set points on some axes only (roll and pitch, roll, yaw; the others level), which
separates the tilt's own pace from what the yaw turns do to it. With --out it writes
comparison.json (every figure) and comparison.md (the table) there.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.simulation import campaign
from attitude_nmpc.simulation.closed_loop import ClosedLoopError, run_closed_loop
from attitude_nmpc.simulation.metrics import compute_metrics
from attitude_nmpc.simulation.motor_plant import MotorOptions
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import SCENARIO_NAMES, Scenario, by_name

CONTROLLERS = ("c-rti", "pid")


def jumps_by_axis(config) -> list[tuple[str, Scenario]]:
    """`jumps` with its set points on some axes only, the others held at 0: where the
    settled error of the full scenario comes from (the tilt's own pace, or the yaw turns)."""
    full = by_name("jumps", config, None)
    cases = []
    for label, kept in (("roll, pitch", (0, 1)), ("roll", (0,)), ("yaw", (2,))):
        setpoints = np.zeros_like(full.setpoints)
        setpoints[:, kept] = full.setpoints[:, kept]
        cases.append((f"jumps, {label} only", dataclasses.replace(full, setpoints=setpoints)))
    return cases


def scenario_row(config, name: str, case: str, scenario: Scenario, motors: MotorOptions,
                 precision: str) -> dict:
    delayed = name != "pid" and config.controller.input_delay_steps == 1
    controller = make_controller(name, config, **({} if name == "pid" else
                                                  {"precision": precision}))
    failure = None
    try:
        tr = run_closed_loop(config, controller, scenario,
                             plant_options=PlantOptions(input_delay=delayed), progress=False,
                             motors=motors)
    except ClosedLoopError as exc:
        tr, failure = exc.trajectory, str(exc)
    m = compute_metrics(tr, config)
    ratios = m["max_constraint_ratio"]
    tilt = np.max(np.abs(tr.eta[:, :2]))
    return {"controller": name, "case": case, "input_delay": delayed,
            "settled_rms_deg": m["settled_rms_angle_error_deg"],
            "angle_ratio": max(ratios["phi"], ratios["theta"]),
            "rate_ratio": max(ratios["omega_x"], ratios["omega_y"]),
            "saturated_share": max(m["motor_saturated_share"]),
            "diverged": int(failure is not None or tilt > campaign.DIVERGENCE_ANGLE),
            "runs": 1, "failure": failure}


def campaign_row(config, name: str, motors: MotorOptions, runs: int, workers,
                 precision: str) -> dict:
    report = campaign.run_campaign(config, runs, workers=workers, controller=name,
                                   **({} if name == "pid" else {"precision": precision}),
                                   motors=motors, delay_compensation=name != "pid",
                                   ranges=campaign.DrawRanges(lag_range=(0.0, 0.0)),
                                   progress=None)
    a = report["aggregate"]
    bounds = a["constraint_violations"]
    return {"controller": name, "case": f"campaign, {runs} runs", "input_delay": "drawn",
            "settled_rms_deg": [a["settled_rms_deg"][axis]["p50"]
                                for axis in ("phi", "theta", "psi")],
            "angle_ratio": max(bounds["phi"]["max_ratio"], bounds["theta"]["max_ratio"]),
            "rate_ratio": max(bounds["omega_x"]["max_ratio"], bounds["omega_y"]["max_ratio"]),
            "saturated_share": max(a["motor_saturated_share"]["mean"]),
            "diverged": a["runs_diverged"], "runs": a["runs"],
            "diverged_runs": a["diverged_runs"]}


def table(rows: list[dict], motors: MotorOptions, config_path: str, precision: str) -> str:
    lines = [f"Motor-level plant, {config_path}, motor time constant "
             f"{1e3 * motors.time_constant:g} ms, the NMPC in {precision}", "",
             "| case | controller | settled RMS phi / theta / psi (deg) | largest angle ratio "
             "| largest rate ratio | motors saturated | diverged |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        rms = " / ".join(f"{v:.2f}" for v in r["settled_rms_deg"])
        lines.append(f"| {r['case']} | {r['controller']} | {rms} | {r['angle_ratio']:.3f} | "
                     f"{r['rate_ratio']:.3f} | {100 * r['saturated_share']:.2f} % | "
                     f"{r['diverged']} / {r['runs']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="examples/crazyflie.toml")
    parser.add_argument("--motor-time-constant", type=float, default=0.07, metavar="SECONDS")
    parser.add_argument("--runs", type=int, default=200, help="runs per campaign (0: none)")
    parser.add_argument("--workers", type=int, help="campaign workers (default: all cores)")
    parser.add_argument("--precision", choices=("double", "float"), default="float",
                        help="the NMPC's arithmetic (default float, the Cortex-M4F's)")
    parser.add_argument("--jumps-by-axis", action="store_true",
                        help="also fly jumps with its set points on roll and pitch only, on "
                             "roll only and on yaw only (the other axes held level)")
    parser.add_argument("--out", help="write comparison.json and comparison.md here")
    args = parser.parse_args(argv)
    config = load_config(args.config)
    motors = MotorOptions(time_constant=args.motor_time_constant)
    cases = [(name, by_name(name, config, None)) for name in SCENARIO_NAMES]
    if args.jumps_by_axis:
        cases += jumps_by_axis(config)
    rows = []
    for case, scenario in cases:
        for name in CONTROLLERS:
            rows.append(scenario_row(config, name, case, scenario, motors, args.precision))
            print(f"{case} {name} done", file=sys.stderr)
    if args.runs > 0:
        for name in CONTROLLERS:
            rows.append(campaign_row(config, name, motors, args.runs, args.workers,
                                     args.precision))
    text = table(rows, motors, args.config, args.precision)
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "comparison.json").write_text(json.dumps(
            {"config": args.config, "motor_time_constant": motors.time_constant,
             "precision": args.precision, "rows": rows}, indent=2) + "\n", encoding="utf-8")
        (out / "comparison.md").write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
