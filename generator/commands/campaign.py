"""`attitude-nmpc campaign`: Monte Carlo robustness runs of the generated C controller."""
from __future__ import annotations

import argparse
import math
import sys
import textwrap
import time
from pathlib import Path

from attitude_nmpc.simulation import campaign
from attitude_nmpc.simulation.campaign_report import summary_table, write_figure, write_report
from attitude_nmpc.config import load_config
from attitude_nmpc.commands.arguments import nonnegative_int, positive_int

EXIT_DIVERGED = 1  # at least one run diverged
EXIT_BAD_INPUT = 2  # bad configuration, option or output directory

DESCRIPTION = textwrap.fill(
    "Monte Carlo closed loops of the generated C controller (c-rti) against the simulated "
    "vehicle. Each run draws, from its own seeded generator, an inertia mismatch per axis "
    f"(uniform in {campaign.INERTIA_RANGE[0]:g}..{campaign.INERTIA_RANGE[1]:g}), gyro noise "
    f"(std up to {campaign.GYRO_NOISE_MAX:g} rad/s), angle noise (std up to "
    f"{campaign.ANGLE_NOISE_MAX:g} rad), a one-sample input delay (probability "
    f"{campaign.DELAY_PROBABILITY:g}) and random set-point steps (roll and pitch within "
    f"{100 * campaign.TILT_FRACTION:g} % of the angle limit, yaw within "
    f"+-{math.degrees(campaign.YAW_RANGE):g} deg, each held {campaign.HOLD_RANGE[0]:g}-"
    f"{campaign.HOLD_RANGE[1]:g} s). Runs in parallel; writes campaign.json and campaign.png "
    "into --out and prints a summary. The same seed gives the same campaign.json, whatever "
    "the number of workers.", width=92)

EPILOG = f"""\
a run diverged: it stopped (the vehicle reached |theta| = 90 deg, or no usable torque), or the
true |phi| or |theta| exceeded {math.degrees(campaign.DIVERGENCE_ANGLE):g} deg.
exit status: 0 no run diverged, 1 at least one run diverged, 2 bad configuration, option or
output directory."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "campaign", help="Monte Carlo robustness runs of the C controller",
        description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", metavar="CONFIG", help="controller configuration file (TOML)")
    p.add_argument("--runs", type=positive_int, required=True, metavar="N",
                   help="number of closed-loop runs")
    p.add_argument("--workers", type=positive_int, metavar="K",
                   help="worker processes (default: all cores; 1 runs in this process)")
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="S",
                   help="seed of the campaign; run i draws from its i-th child (default: 0)")
    p.add_argument("--steps", type=positive_int, default=campaign.DEFAULT_STEPS,
                   metavar="STEPS", help=f"samples per run (default: {campaign.DEFAULT_STEPS})")
    p.add_argument("--out", metavar="DIR",
                   help="write campaign.json and campaign.png into DIR (created if needed; "
                        "default: campaign-<name> in the current directory)")
    p.add_argument("--precision", choices=("double", "float"), default="double",
                   help="arithmetic of the generated C controller (default: double)")
    p.add_argument("--delay-compensation", action="store_true",
                   help="the delay is known: the runs that draw it use a controller with "
                        "[controller] input_delay_steps = 1 (default: the delay is not "
                        "modeled, a stress test)")
    p.set_defaults(run=run)


def _error(message: str) -> None:
    print(f"attitude-nmpc campaign: error: {message}", file=sys.stderr)


def run(args) -> int:
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    out = Path(args.out) if args.out else Path(f"campaign-{config.name}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _error(f"cannot create the output directory {out}: {exc.strerror}")
        return EXIT_BAD_INPUT
    start = time.perf_counter()
    report = campaign.run_campaign(config, args.runs, seed=args.seed, steps=args.steps,
                                   workers=args.workers, precision=args.precision,
                                   delay_compensation=args.delay_compensation)
    wall = time.perf_counter() - start
    written = [write_report(report, out), write_figure(report, out)]
    print(summary_table(report))
    workers = args.workers or campaign.default_workers()
    print(f"wall time {wall:.1f} s with {workers} worker(s); wrote "
          + ", ".join(str(p) for p in written))
    return EXIT_DIVERGED if report["aggregate"]["runs_diverged"] else 0
