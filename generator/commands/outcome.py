"""How the sub-commands end: one set of exit codes, one way to print why.

0: done (certified, verified, ...); 1: the command ran and its check failed (a certificate, a
lockstep, a diverged run, a refused design) or the build or run failed; 2: bad input (a
configuration, an option, a file, something not installed). The CLI reports configuration
errors with 2 itself (cli.py)."""
from __future__ import annotations

import sys

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


def error(command: str, message: str) -> int:
    """Bad input: one line on stderr, exit 2."""
    print(f"attitude-nmpc {command}: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def failed(command: str, message: str) -> int:
    """The run or its check failed: one line on stderr, exit 1."""
    print(f"attitude-nmpc {command}: failed: {message}", file=sys.stderr)
    return EXIT_FAILED
