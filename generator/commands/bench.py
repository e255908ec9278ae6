"""`attitude-nmpc bench`: host timing of the generated controller (verify/bench_<backend>.py)."""
from __future__ import annotations

import argparse

from attitude_nmpc import backends, entry_points
from attitude_nmpc.build.cbuild import BuildError
from attitude_nmpc.codegen.rti import GenerateError
from attitude_nmpc.commands.arguments import (add_renamed_option, add_samples_option,
                                              config_command, nonnegative_int)
from attitude_nmpc.commands.outcome import EXIT_OK, error, failed
from attitude_nmpc.config import ConfigError, load_config
from attitude_nmpc.simulation.closed_loop import ClosedLoopError
from attitude_nmpc.verify import bench_rti as benchmark

DESCRIPTION = f"""\
Generate and build the C controller (both timed), then time <name>_step in a C harness over
the `paper` scenario's closed loop (its measured states and set points replayed, no Python
in the timed loop), in double and in float: mean, median, min, max and std in microseconds,
and the certified steps. In the same run, python-ipopt is timed on the first steps of the
scenario for the ratio; the double controller is also timed on the steps and jumps
scenarios for the slowest step over the median of each scenario. Goals (reported, not
enforced): median <= {benchmark.GOAL_MEDIAN_US:g} us and max <= {benchmark.GOAL_MAX_US:g} us per step,
max / median <= {benchmark.GOAL_MAX_OVER_MEDIAN:g} per scenario."""

def _horizons(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected integers separated by commas, got "
                                         f"{text!r}") from None
    if not values or any(v < 1 for v in values):
        raise argparse.ArgumentTypeError(f"horizons must be integers >= 1, got {text!r}")
    return values


def add_parser(subparsers) -> None:
    p = config_command(subparsers, "bench", "time the generated C controller", DESCRIPTION)
    p.add_argument("--horizon", type=_horizons, metavar="N[,N...]",
                   help="horizons to time, one row each, e.g. 5,10,20,40 (default: the "
                        "configuration's)")
    add_samples_option(p, help="closed-loop samples timed (default: the paper scenario's "
                                "1500)")
    add_renamed_option(p, "--ipopt-samples", "--ipopt-steps", type=nonnegative_int, default=100,
                       metavar="N", help="samples of python-ipopt timed for the ratio (default: "
                                         "100; 0: skip)")
    p.add_argument("--backend", choices=tuple(backends.BACKENDS), default=backends.DEFAULT,
                   help=backends.backend_help() + " (ipopt: double only)")
    p.set_defaults(run=run)


def run(args) -> int:
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    for N in args.horizon or []:
        try:
            config.with_changes(horizon_steps=N)
        except ConfigError as exc:
            return error("bench", f"--horizon {N}: {exc.reason}")
    backend = backends.BACKENDS[args.backend]
    try:
        results = backend.function("bench")(config, args.horizon, args.samples,
                                                   args.ipopt_samples)
        print(backend.function("bench_report")(results))
    except (entry_points.Unavailable, GenerateError) as exc:
        return error("bench", str(exc))
    except (BuildError, ClosedLoopError) as exc:
        return failed("bench", str(exc))
    return EXIT_OK
