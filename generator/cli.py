"""The `attitude-nmpc` command: one sub-command per module in attitude_nmpc.commands."""
from __future__ import annotations

import argparse
import importlib
import sys

from attitude_nmpc import __version__
from attitude_nmpc.commands import COMMANDS
from attitude_nmpc.config import ConfigError

EXIT_BAD_CONFIG = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="attitude-nmpc",
        description="Design, simulate, generate and verify a stabilizing NMPC attitude "
                    "controller (computed-torque terminal set) for multicopters.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module = importlib.import_module(f".commands.{name}", __package__)
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ConfigError as exc:
        print(f"attitude-nmpc: error: {exc}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except KeyboardInterrupt:
        print("attitude-nmpc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
