"""`attitude-nmpc verify`: the generated C controller against python-rti (lockstep.py)."""
from __future__ import annotations

import argparse
import sys

from attitude_nmpc.verify import lockstep_rti as lockstep
from attitude_nmpc.build.cbuild import BuildError
from attitude_nmpc.simulation.closed_loop import ClosedLoopError
from attitude_nmpc.config import load_config
from attitude_nmpc.commands.generate import BackendUnavailable, backend_function
from attitude_nmpc.commands.arguments import number_triple, positive_int

EXIT_FAILED = 1  # the C controller does not match its specification
EXIT_BAD_INPUT = 2

DESCRIPTION = f"""\
Generate and build the C controller and run it on the `paper` scenario's closed loop.
double: in lockstep with python-rti (the same measured state to both every step): the
torques must agree within {lockstep.DOUBLE_TOLERANCE:g} u_max on every step and the statuses
must be identical; the QP iterates are compared too, and the first differing step reported.
float: the float C closed loop against the double C closed loop: every axis' RMS tracking
error within {100 * lockstep.FLOAT_RMS_TOLERANCE:g} % of double's, and the same constraint
record. Exit status 0 when every check passes, 1 when one fails, 2 on bad input."""

BACKENDS = {"rti": None, "ipopt": "attitude_nmpc.verify.lockstep_ipopt:run"}


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("verify", help="check the C controller against python-rti",
                              description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", metavar="CONFIG", help="controller configuration file (TOML)")
    p.add_argument("--precision", choices=("double", "float", "both"), default="both",
                   help="which check to run (default: both)")
    p.add_argument("--steps", type=positive_int, metavar="N",
                   help="closed-loop steps (default: the paper scenario's 1500)")
    p.add_argument("--disturbance", type=number_triple, metavar="DX,DY,DZ",
                   default=(0.0, 0.0, 0.0),
                   help="a constant body torque on the plant of the double lockstep, N m "
                        "(default: 0,0,0): with a [disturbance] table, the estimates d_hat "
                        "are compared too")
    p.add_argument("--backend", choices=tuple(BACKENDS), default="rti",
                   help="rti: the generated SQP-RTI controller (default); ipopt: the Ipopt "
                        "backend's own verification")
    p.set_defaults(run=run)


def _error(message: str) -> int:
    print(f"attitude-nmpc verify: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def run(args) -> int:
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    if args.backend == "ipopt":
        try:
            verify = backend_function("ipopt", BACKENDS["ipopt"])
        except BackendUnavailable as exc:
            return _error(str(exc))
        return int(verify(config, args))
    passed = True
    try:
        if args.precision in ("double", "both"):
            report = lockstep.double_lockstep(config, args.steps,
                                              disturbance=args.disturbance)
            print(report.summary())
            passed &= report.passed
        if args.precision in ("float", "both"):
            report = lockstep.float_against_double(config, args.steps)
            print(report.summary())
            passed &= report.passed
    except (BuildError, ClosedLoopError) as exc:
        print(f"attitude-nmpc verify: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    return 0 if passed else EXIT_FAILED
