"""Sub-commands of the CLI. Each module defines add_parser(subparsers), which registers the
sub-command and sets `run` (a function of the parsed arguments that returns the exit code)."""

COMMANDS = (
    "design",
    "simulate",
    "compare",
    "generate",
    "verify",
    "bench",
    "target_report",
    "campaign",
)
