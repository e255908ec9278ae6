"""argparse pieces shared by the sub-commands: the parser of a command that reads a
configuration, and the option types (each refuses a bad value with one clear line)."""
from __future__ import annotations

import argparse
import math
import sys


def config_command(subparsers, name: str, help: str, description: str, epilog: str | None = None,
                   raw_description: bool = False) -> argparse.ArgumentParser:
    """The parser of the sub-command `name CONFIG ...` (its texts kept as written with
    raw_description)."""
    p = subparsers.add_parser(
        name, help=help, description=description, epilog=epilog,
        formatter_class=(argparse.RawDescriptionHelpFormatter if raw_description
                         else argparse.HelpFormatter))
    p.add_argument("config", metavar="CONFIG", help="controller configuration file (TOML)")
    return p


class _DeprecatedAlias(argparse.Action):
    """An old option name kept for one release: stores into the new option's dest and warns
    on stderr."""

    def __init__(self, option_strings, dest, new_name: str, **kwargs):
        self.new_name = new_name
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: warning: {option_string} is deprecated and will be removed in "
              f"the next release; use {self.new_name}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_renamed_option(parser, new: str, old: str, **kwargs) -> None:
    """The option `new`, and `old` as its deprecated alias (same dest, type and default; a
    warning on stderr when used). Giving both is refused, as giving either twice would not."""
    group = parser.add_mutually_exclusive_group()
    action = group.add_argument(new, **kwargs)
    group.add_argument(old, action=_DeprecatedAlias, new_name=new, dest=action.dest,
                       type=kwargs.get("type"), metavar=kwargs.get("metavar"),
                       default=argparse.SUPPRESS, help=f"deprecated alias of {new}")


def add_samples_option(parser, help: str, default=None) -> None:
    """--samples N, the number of samples (controller steps) to run; --steps is its deprecated
    alias (docs/method.md §0.1: `steps` is a scenario's name)."""
    add_renamed_option(parser, "--samples", "--steps", type=positive_int, metavar="N",
                       default=default, help=help)


def integer_at_least(minimum: int):
    """The type of an integer option that must be >= minimum."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    return parse


positive_int = integer_at_least(1)
nonnegative_int = integer_at_least(0)


def number_within(accepts, requirement: str):
    """The type of a finite number option for which accepts(value) holds ("must be ...")."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if not accepts(value):
            raise argparse.ArgumentTypeError(f"must be {requirement}, got {value!r}")
        return value
    return parse


positive_number = number_within(lambda v: v > 0, "> 0")
nonnegative_number = number_within(lambda v: v >= 0, ">= 0")
fraction = number_within(lambda v: 0 <= v <= 1, "in [0, 1]")


def _triple(text: str, *, positive: bool) -> tuple[float, float, float]:
    """a,b,c: three finite numbers (each > 0 with positive)."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers a,b,c, got {text!r}")
    values = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {part!r}") from None
        if not math.isfinite(value) or (positive and value <= 0):
            raise argparse.ArgumentTypeError(
                f"expected a finite number{' > 0' if positive else ''}, got {part!r}")
        values.append(value)
    return tuple(values)


def number_triple(text: str) -> tuple[float, float, float]:
    """a,b,c: three finite numbers, e.g. a torque per axis."""
    return _triple(text, positive=False)


def positive_triple(text: str) -> tuple[float, float, float]:
    """a,b,c: three finite numbers > 0, e.g. a scale factor per axis."""
    return _triple(text, positive=True)


def add_motor_arguments(group) -> None:
    """--plant and --motor-time-constant (simulate and campaign)."""
    from attitude_nmpc.simulation.motor_plant import DEFAULT_TIME_CONSTANT, PLANTS
    group.add_argument("--plant", choices=PLANTS, default="torque",
                       help="torque: the rigid body driven by the body torques (default); "
                            "motors: four motors with first-order speed dynamics, thrust "
                            "proportional to speed squared and clipped to [0, thrust_max], "
                            "mixed by the Crazyflie firmware's power distribution in its 1 kHz "
                            "loop, with the collective thrust that holds the altitude (needs a "
                            "[motors] table)")
    group.add_argument("--motor-time-constant", type=nonnegative_number, metavar="SECONDS",
                       help="time constant of the motors' speed (s; --plant motors; default: "
                            "the [actuator] table's time_constant, else "
                            f"{DEFAULT_TIME_CONSTANT:g})")


def motor_options(args, config):
    """The MotorOptions of --plant motors (None for the body-torque plant), or ValueError."""
    from attitude_nmpc.simulation.motor_plant import MotorOptions, configured_time_constant
    if args.plant != "motors":
        if args.motor_time_constant is not None:
            raise ValueError("--motor-time-constant needs --plant motors")
        if args.controller == "pid":
            raise ValueError("the pid controller flies the motors in the firmware's loop: it "
                             "needs --plant motors")
        return None
    if config.motors is None:
        raise ValueError(f"--plant motors needs a [motors] table in {args.config}")
    tau = (configured_time_constant(config) if args.motor_time_constant is None
           else args.motor_time_constant)
    return MotorOptions(time_constant=tau)
