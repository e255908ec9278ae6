"""`attitude-nmpc generate`: write the self-contained C controller of a configuration."""
from __future__ import annotations

import sys
from pathlib import Path

from attitude_nmpc import api, entry_points
from attitude_nmpc.codegen.rti import GenerateError, check_name
from attitude_nmpc.config import load_config

EXIT_REFUSED = 1  # the design is not certified (see generation_checks.py); --force overrides
EXIT_BAD_INPUT = 2  # bad configuration, name, option or output directory

DESCRIPTION = """\
Generate the C controller of a configuration into DIR: <name>.h (the API), <name>_config.h
(dimensions, real type, constants), <name>.c, the CasADi stage functions <name>_model.c/.h,
the QP runtime, a CMakeLists.txt with a static library target <name>, and a README. It needs
nothing but a C99 compiler and libm. Existing files of the same names are replaced; nothing
else in DIR is touched.

A design that `attitude-nmpc design` does not certify (a failing certificate, or limits that
leave no terminal set, with a [disturbance] table those of the torque left for control) is
refused (exit 1) unless --force is given."""

BACKENDS = {
    "rti": "attitude_nmpc.codegen.rti:generate",  # SQP-RTI with the dense QP of c_runtime/
    "ipopt": "attitude_nmpc.codegen.ipopt:generate",  # the full NLP through Debian's Ipopt
}


BackendUnavailable = entry_points.Unavailable


def backend_function(backend: str, entry: str):
    """The function behind "module:function", or BackendUnavailable naming what is missing."""
    return entry_points.load(entry, f"the {backend!r} backend")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("generate", help="generate the C controller",
                              description=DESCRIPTION)
    p.add_argument("config", metavar="CONFIG", help="controller configuration file (TOML)")
    p.add_argument("-o", "--out", metavar="DIR", required=True,
                   help="output directory (created if needed)")
    p.add_argument("--precision", choices=("double", "float"), default="double",
                   help="arithmetic of the generated code (default: double; float for "
                        "single-precision FPUs such as the Cortex-M4F)")
    p.add_argument("--name", metavar="NAME",
                   help="C prefix of every symbol and file, [a-z][a-z0-9_]* (default: the "
                        "configuration's name)")
    p.add_argument("--backend", choices=tuple(BACKENDS), default="rti",
                   help="rti: SQP real-time iteration with our dense QP (default); ipopt: the "
                        "full NLP solved by Ipopt (needs libipopt on the target)")
    p.add_argument("--force", action="store_true",
                   help="generate even a design whose certificates fail (with a warning): "
                        "its stability guarantee does not hold")
    p.set_defaults(run=run)


def _error(message: str) -> int:
    print(f"attitude-nmpc generate: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def run(args) -> int:
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    try:
        name = check_name(args.name if args.name is not None else config.name)
    except GenerateError as exc:
        return _error(str(exc))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return _error(f"{out} exists and is not a directory")
    reasons = api.refusals(config)
    if reasons:
        lines = "\n".join(f"  - {r}" for r in reasons)
        if not args.force:
            print(f"attitude-nmpc generate: refused: {args.config} is not certified:\n{lines}\n"
                  "  (--force generates it anyway, without the stability guarantee)",
                  file=sys.stderr)
            return EXIT_REFUSED
        print(f"attitude-nmpc generate: warning: generating an uncertified design (--force):"
              f"\n{lines}", file=sys.stderr)
    try:
        if args.backend == "rti":
            generate = backend_function("rti", BACKENDS["rti"])
            written = generate(config, out, name, args.precision)
        else:
            if args.precision != "double":
                return _error("the ipopt backend generates double precision only")
            generate = backend_function("ipopt", BACKENDS["ipopt"])
            written = generate(config, out, name)
    except BackendUnavailable as exc:
        return _error(str(exc))
    except GenerateError as exc:
        return _error(str(exc))
    except OSError as exc:
        return _error(f"cannot write into {out}: {exc.strerror or exc}")
    print(f"wrote {len(written)} files of the {name} controller ({args.backend}, "
          f"{args.precision}) into {out}:")
    for path in written:
        print(f"  {Path(path).name}")
    return 0
