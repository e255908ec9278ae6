"""`attitude-nmpc verify`: the generated C controller against its Python reference."""
from __future__ import annotations


from attitude_nmpc import backends, entry_points
from attitude_nmpc.build.cbuild import BuildError
from attitude_nmpc.codegen.rti import GenerateError
from attitude_nmpc.commands.arguments import add_samples_option, config_command, number_triple
from attitude_nmpc.commands.outcome import EXIT_FAILED, EXIT_OK, error, failed
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.base import InputRefused
from attitude_nmpc.simulation.closed_loop import ClosedLoopError
from attitude_nmpc.verify import lockstep_ipopt, lockstep_rti

DESCRIPTION = f"""\
Generate and build the C controller and run it on the `paper` scenario's closed loop.
rti, double: in lockstep with python-rti (the same measured state to both every step): the
torques must agree within max({lockstep_rti.DOUBLE_TOLERANCE:g}, cond x eps) u_max on every
step (cond: the condition number of the step's QP Hessians) and the statuses must be
identical; the QP iterates are compared too, and the first differing step
reported. rti, float: the float C closed loop against the double C closed loop: every axis'
RMS tracking error within {100 * lockstep_rti.FLOAT_RMS_TOLERANCE:g} % of double's, and the
same constraint record. ipopt: in lockstep with python-ipopt, torques within
{lockstep_ipopt.TOLERANCE:g} u_max where both converge. Exit status 0 when every check passes,
1 when one fails, 2 on bad input."""


def add_parser(subparsers) -> None:
    p = config_command(subparsers, "verify", "check the C controller against its reference",
                       DESCRIPTION, raw_description=True)
    p.add_argument("--precision", choices=lockstep_rti.VERIFY_PRECISIONS, default="both",
                   help="which check to run (default: both; the ipopt backend is double only)")
    add_samples_option(p, help="closed-loop samples (default: the paper scenario's 1500)")
    p.add_argument("--disturbance", type=number_triple, metavar="DX,DY,DZ",
                   default=(0.0, 0.0, 0.0),
                   help="a constant body torque on the plant of the double lockstep, N m "
                        "(default: 0,0,0): with a [disturbance] table, the estimates d_hat "
                        "are compared too")
    p.add_argument("--backend", choices=tuple(backends.BACKENDS), default=backends.DEFAULT,
                   help=backends.backend_help())
    p.set_defaults(run=run)


def run(args) -> int:
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    try:
        verify = backends.BACKENDS[args.backend].function("verify")
        reports = verify(config, args.precision, args.samples, disturbance=args.disturbance)
    except (entry_points.Unavailable, GenerateError) as exc:
        return error("verify", str(exc))
    except (BuildError, ClosedLoopError, InputRefused) as exc:
        return failed("verify", str(exc))
    for report in reports:
        print(report.summary())
    return EXIT_OK if all(r.passed for r in reports) else EXIT_FAILED
