"""`attitude-nmpc generate`: write the self-contained C controller of a configuration."""
from __future__ import annotations

import sys
from pathlib import Path

from attitude_nmpc import api, backends, entry_points
from attitude_nmpc.codegen.rti import GenerateError, check_name
from attitude_nmpc.commands.arguments import config_command
from attitude_nmpc.commands.outcome import EXIT_FAILED, EXIT_OK, error
from attitude_nmpc.config import load_config
from attitude_nmpc.problem import work_budget
from attitude_nmpc.problem.ocp import DisturbanceUnsupported

DESCRIPTION = """\
Generate the C controller of a configuration into DIR: <name>.h (the API, with an opaque
workspace) and <name>_config.h (real type, dimensions, workspace size, limits), the two headers
a firmware includes; <name>_internal.h (the internal dimensions and constants, the workspace's
layout) and <name>_data.c (the configuration's arrays, defined once), the CasADi model
<name>_model.c/.h with its typed calls, the hand-written controller and QP runtime
(c_runtime/), a CMakeLists.txt with a static library target <name>, and a README. The rti backend needs nothing but a C99 compiler and libm; the ipopt backend
(double only) links Ipopt. Existing files of the same names are replaced; nothing else in DIR
is touched.

A design that `attitude-nmpc design` does not certify (a failing certificate, or limits that
leave no terminal set, with a [disturbance] table those of the torque left for control) is
refused (exit 1) unless --force is given."""

def add_parser(subparsers) -> None:
    p = config_command(subparsers, "generate", "generate the C controller", DESCRIPTION)
    p.add_argument("-o", "--out", metavar="DIR", required=True,
                   help="output directory (created if needed)")
    p.add_argument("--precision", choices=("double", "float"), default="double",
                   help="arithmetic of the generated code (default: double; float for "
                        "single-precision FPUs such as the Cortex-M4F)")
    p.add_argument("--name", metavar="NAME",
                   help="C prefix of every symbol and file, [a-z][a-z0-9_]* (default: the "
                        "configuration's name)")
    p.add_argument("--backend", choices=tuple(backends.BACKENDS), default=backends.DEFAULT,
                   help=backends.backend_help())
    p.add_argument("--force", action="store_true",
                   help="generate even a design whose certificates fail (with a warning): "
                        "its stability guarantee does not hold")
    p.set_defaults(run=run)


def run(args) -> int:
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    try:
        name = check_name(args.name if args.name is not None else config.name)
    except GenerateError as exc:
        return error("generate", str(exc))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return error("generate", f"{out} exists and is not a directory")
    warning = work_budget.warning(config)
    if warning and args.backend == "rti":
        print(f"attitude-nmpc generate: warning: {warning}", file=sys.stderr)
    reasons = api.refusals(config)
    if reasons:
        lines = "\n".join(f"  - {r}" for r in reasons)
        if not args.force:
            print(f"attitude-nmpc generate: refused: {args.config} is not certified:\n{lines}\n"
                  "  (--force generates it anyway, without the stability guarantee)",
                  file=sys.stderr)
            return EXIT_FAILED
        print(f"attitude-nmpc generate: warning: generating an uncertified design (--force):"
              f"\n{lines}", file=sys.stderr)
    try:
        generate = backends.BACKENDS[args.backend].function("generate")
        written = generate(config, out, name, args.precision)
    except (entry_points.Unavailable, GenerateError, DisturbanceUnsupported) as exc:
        return error("generate", str(exc))
    except OSError as exc:
        return error("generate", f"cannot write into {out}: {exc.strerror or exc}")
    print(f"wrote {len(written)} files of the {name} controller ({args.backend}, "
          f"{args.precision}) into {out}:")
    for path in written:
        print(f"  {Path(path).name}")
    return EXIT_OK
