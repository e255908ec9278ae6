"""`attitude-nmpc campaign`: Monte Carlo robustness runs of the generated C controller."""
from __future__ import annotations

import argparse
import json
import math
import textwrap
import time
from pathlib import Path

from attitude_nmpc.simulation import campaign
from attitude_nmpc.simulation.campaign_replay import replay_run, run_lines
from attitude_nmpc.simulation.metrics import compute_metrics, summary, write_metrics
from attitude_nmpc.simulation.trajectory_io import write_trajectory
from attitude_nmpc.simulation.campaign_workers import SchedulerError, default_workers
from attitude_nmpc.simulation.campaign_report import summary_table, write_figure, write_report
from attitude_nmpc.config import load_config
from attitude_nmpc.commands.outcome import EXIT_FAILED, EXIT_OK, error
from attitude_nmpc.commands.arguments import (add_motor_arguments, add_samples_option,
                                             config_command, fraction, motor_options,
                                             nonnegative_int, positive_int)


RUN_FILE = "run.json"  # --replay-run: the run's entry of campaign.json

DESCRIPTION = textwrap.fill(
    "Monte Carlo closed loops of the generated C controller (c-rti) against the simulated "
    "vehicle. Each run draws, from its own seeded generator, an inertia mismatch per axis "
    f"(uniform in {campaign.INERTIA_RANGE[0]:g}..{campaign.INERTIA_RANGE[1]:g}), gyro noise "
    f"(std up to {campaign.GYRO_NOISE_MAX:g} rad/s), angle noise (std up to "
    f"{campaign.ANGLE_NOISE_MAX:g} rad), a one-sample input delay (probability "
    f"{campaign.DELAY_PROBABILITY:g}), a first-order actuator lag (time constant uniform in "
    "--actuator-lag-ms, not modeled by the controller; with an [actuator] table, --lag-ratio "
    "times the modeled one), a constant body torque (uniform within "
    "the [disturbance] table's torque_max, zero without the table; a share --overload-share "
    f"of the runs at {campaign.OVERLOAD_FACTOR:g}x the bound, reported apart) and random "
    "set-point steps (roll and pitch within "
    f"{100 * campaign.TILT_FRACTION:g} % of the angle limit, yaw within "
    f"+-{math.degrees(campaign.YAW_RANGE):g} deg, each held {campaign.HOLD_RANGE[0]:g}-"
    f"{campaign.HOLD_RANGE[1]:g} s). Reports per run whether it failed (diverged, beyond "
    f"{campaign.FAILURE_LIMIT_RATIO:g}x a limit, or a hold ended more than "
    f"{campaign.FAILURE_OFFSET:g} deg off), whether it diverged, the steady-state "
    f"offset (mean error over the last {campaign.OFFSET_WINDOW:g} s of each hold of at least "
    f"{campaign.OFFSET_MIN_HOLD:g} s), the worst "
    "constraint ratio on the true plant and the status shares; over the campaign the 95th "
    "percentile offset, the largest actuator lag with no divergence, the axes the failed "
    f"runs ended off on and the failed runs in {campaign.LAG_BINS} bands of the drawn lag, "
    "with and without the delay. Runs in parallel "
    "(local processes, or a Dask cluster with --scheduler); writes campaign.json and campaign.png "
    "into --out and prints a summary. The same seed gives the same campaign.json, whatever "
    "the number of workers or a Dask cluster. --controller pid runs the Crazyflie firmware's "
    "PID instead (no delay: it runs in the firmware's loop), and --plant motors the "
    "motor-level plant (four motors through the firmware's power distribution; the torque "
    "lag is then that of the motors, --motor-time-constant, and --actuator-lag-ms defaults "
    "to 0,0). --replay-run I flies run I again alone, with the same options, and writes its "
    "trajectory.", width=92)

EPILOG = f"""\
a run diverged: it stopped (the vehicle reached |theta| = 90 deg, or no usable torque), or the
true |phi| or |theta| exceeded {math.degrees(campaign.DIVERGENCE_ANGLE):g} deg.
a run failed: it diverged, or left an angle, rate or torque limit by more than \
{campaign.FAILURE_LIMIT_RATIO:g}x on the
true plant, or ended a hold of at least {campaign.OFFSET_MIN_HOLD:g} s more than \
{campaign.FAILURE_OFFSET:g} deg off its set point. The summary
prints the failed runs first.
exit status: 0 no run failed, 1 at least one run within the disturbance bound failed (the
overload runs are reported apart and do not count), 2 bad configuration, option, output
directory or an unreachable Dask scheduler."""


def lag_range_ms(text: str) -> tuple[float, float]:
    """MIN,MAX in milliseconds -> seconds."""
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MIN,MAX in ms, got {text!r}") from None
    if not (math.isfinite(hi) and 0 <= lo <= hi):
        raise argparse.ArgumentTypeError(f"expected 0 <= MIN <= MAX (ms), got {text!r}")
    return lo * 1e-3, hi * 1e-3


def positive_float_text(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def lag_draw(args, config, motors) -> tuple[tuple[float, float], float | None]:
    """The range of the true lag's time constant (s) and the configured one it is a ratio of
    (None: drawn in ms, not as a ratio). ValueError for options that do not fit."""
    configured = campaign.configured_lag(config)
    if args.lag_ratio is not None:
        if configured is None:
            raise ValueError("--lag-ratio draws the lag as a ratio of the configured one: the "
                             "configuration has no [actuator] table (use --actuator-lag-ms)")
        if args.actuator_lag_ms is not None:
            raise ValueError("give --lag-ratio or --actuator-lag-ms, not both")
        lo, hi = args.lag_ratio
        if lo > hi:
            raise ValueError(f"--lag-ratio MIN MAX needs MIN <= MAX, got {lo:g} {hi:g}")
    if motors is not None:
        if args.lag_ratio is not None or (args.actuator_lag_ms or (0, 0))[1] > 0:
            raise ValueError("--plant motors has no body-torque lag to draw: the motors' time "
                             "constant is --motor-time-constant")
        return (0.0, 0.0), None
    if args.actuator_lag_ms is not None:
        return args.actuator_lag_ms, None
    if configured is None:
        return campaign.LAG_RANGE, None
    lo, hi = args.lag_ratio if args.lag_ratio is not None else campaign.LAG_RATIO_RANGE
    return (lo * configured, hi * configured), configured


def add_parser(subparsers) -> None:
    p = config_command(subparsers, "campaign", "Monte Carlo robustness runs of the C controller",
                       DESCRIPTION, EPILOG, raw_description=True)
    p.add_argument("--runs", type=positive_int, metavar="N",
                   help="number of closed-loop runs (required, but with --replay-run)")
    p.add_argument("--replay-run", type=nonnegative_int, metavar="I",
                   help="fly run I of the campaign of these options again, alone (in this "
                        "process), and write its run.json (its entry of campaign.json), "
                        "trajectory.csv and metrics.json into --out (default: "
                        "campaign-<name>-run<I>) instead of running the campaign")
    p.add_argument("--plot", action="store_true",
                   help="with --replay-run: also write the run's PNG figures into --out, as "
                        "simulate --plot does")
    p.add_argument("--workers", type=positive_int, metavar="K",
                   help="worker processes (default: all cores; 1 runs in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the runs on the Dask distributed cluster of this scheduler "
                        "(e.g. tcp://host:8786) instead of local processes; the same "
                        "campaign.json as the local pool for the same seed")
    lo, hi = (1e3 * v for v in campaign.LAG_RANGE)
    p.add_argument("--actuator-lag-ms", type=lag_range_ms, metavar="MIN,MAX",
                   help="range of the actuator lag's time constant, drawn uniformly (ms; "
                        f"default: {lo:g},{hi:g}; with --plant motors 0,0, the only range it "
                        "takes)")
    p.add_argument("--lag-ratio", type=positive_float_text, nargs=2, metavar=("MIN", "MAX"),
                   help="with an [actuator] table: the true lag's time constant drawn "
                        "uniformly in MIN..MAX times the configured one (default: "
                        f"{campaign.LAG_RATIO_RANGE[0]:g} {campaign.LAG_RATIO_RANGE[1]:g} with "
                        "the table on the body-torque plant; not with --actuator-lag-ms); the "
                        "summary prints the lag margin, the largest ratio with no divergence")
    p.add_argument("--overload-share", type=fraction, default=campaign.OVERLOAD_SHARE,
                   metavar="P", help=f"share of the runs whose disturbance is "
                                     f"{campaign.OVERLOAD_FACTOR:g}x the [disturbance] bound "
                                     f"(default: {campaign.OVERLOAD_SHARE:g}; none without "
                                     "the table)")
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="S",
                   help="seed of the campaign; run i draws from its i-th child (default: 0)")
    add_samples_option(p, default=campaign.DEFAULT_STEPS,
                       help=f"samples per run (default: {campaign.DEFAULT_STEPS})")
    p.add_argument("--out", metavar="DIR",
                   help="write campaign.json and campaign.png into DIR (created if needed; "
                        "default: campaign-<name> in the current directory)")
    p.add_argument("--precision", choices=("double", "float"), default="double",
                   help="arithmetic of the generated C controller (default: double)")
    p.add_argument("--controller", choices=("c-rti", "pid"), default="c-rti",
                   help="c-rti: the generated C controller (default); pid: the Crazyflie "
                        "firmware's cascaded PID in its 1 kHz loop (--plant motors)")
    add_motor_arguments(p)
    p.add_argument("--delay-compensation", action="store_true",
                   help="the delay is known: the runs that draw it use a controller with "
                        "[controller] input_delay_steps = 1, the others one with 0 (default: "
                        "the configuration's controller for all, the delay is not modeled, "
                        "a stress test)")
    p.set_defaults(run=run)


def option_error(args) -> str | None:
    """What is wrong with the options besides the configuration (None: nothing)."""
    if args.replay_run is None:
        if args.runs is None:
            return "the following argument is required: --runs N (or --replay-run I)"
        if args.plot:
            return "--plot draws one run's figures: it needs --replay-run I"
        return None
    if args.runs is not None and args.replay_run >= args.runs:
        return (f"--replay-run {args.replay_run} is not among the {args.runs} runs "
                f"(0..{args.runs - 1})")
    if args.scheduler is not None or args.workers is not None:
        return ("--replay-run flies one run in this process: --workers and --scheduler do "
                "not apply")
    return None


def run(args) -> int:
    wrong = option_error(args)
    if wrong is not None:
        return error("campaign", wrong)
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    try:
        motors = motor_options(args, config)
    except ValueError as exc:
        return error("campaign", str(exc))
    try:
        lag_range, configured_lag = lag_draw(args, config, motors)
    except ValueError as exc:
        return error("campaign", str(exc))
    default_out = (f"campaign-{config.name}" if args.replay_run is None
                   else f"campaign-{config.name}-run{args.replay_run}")
    out = Path(args.out) if args.out else Path(default_out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return error("campaign", f"cannot create the output directory {out}: {exc.strerror}")
    ranges = campaign.DrawRanges(lag_range=lag_range, overload_share=args.overload_share,
                                 configured_lag=configured_lag)
    if args.replay_run is not None:
        return replay(args, config, ranges, motors, out)
    start = time.perf_counter()
    try:
        report = campaign.run_campaign(config, args.runs, seed=args.seed, steps=args.samples,
                                       workers=args.workers, precision=args.precision,
                                       delay_compensation=args.delay_compensation,
                                       ranges=ranges, scheduler=args.scheduler,
                                       controller=args.controller, motors=motors)
    except SchedulerError as exc:
        return error("campaign", str(exc))
    wall = time.perf_counter() - start
    written = [write_report(report, out), write_figure(report, out)]
    print(summary_table(report))
    where = (f"on the Dask cluster at {args.scheduler}" if args.scheduler else
             f"with {args.workers or default_workers()} worker(s)")
    print(f"wall time {wall:.1f} s {where}; wrote " + ", ".join(str(p) for p in written))
    if report["aggregate"]["runs_failed"]:
        print("to look at a failed run: the same command with --replay-run I (and --plot) "
              "flies run I again and writes its trajectory")
    return EXIT_FAILED if report["aggregate"]["runs_failed"] else EXIT_OK


def replay(args, config, ranges, motors, out: Path) -> int:
    """--replay-run I: run I alone, its trajectory written (exit 1 when it failed within the
    disturbance bound, as the campaign's)."""
    replayed = replay_run(config, args.replay_run, seed=args.seed, steps=args.samples,
                          precision=args.precision,
                          delay_compensation=args.delay_compensation, ranges=ranges,
                          controller=args.controller, motors=motors)
    result, trajectory = replayed.result, replayed.trajectory
    print("\n".join(run_lines(result, ranges.configured_lag)))
    written = [out / RUN_FILE]
    (out / RUN_FILE).write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    if trajectory.steps:
        metrics = compute_metrics(trajectory, config)
        print(summary(metrics))
        written += [write_trajectory(trajectory, out), write_metrics(metrics, out)]
        if args.plot:
            from attitude_nmpc.simulation.plots import write_figures  # matplotlib
            written += write_figures(trajectory, config, metrics, out)
    print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_FAILED if result["failed"] and not result["overload"] else EXIT_OK
