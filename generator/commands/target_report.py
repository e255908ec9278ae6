"""`attitude-nmpc target-report`: the controller's footprint on a Cortex-M4F (QEMU)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from attitude_nmpc.target import report as target_report
from attitude_nmpc.codegen.rti import GenerateError
from attitude_nmpc.commands.arguments import add_samples_option, config_command, positive_number
from attitude_nmpc.commands.outcome import EXIT_OK, error, failed
from attitude_nmpc.config import load_config
from attitude_nmpc.simulation.scenarios import SCENARIO_NAMES, SetpointError, from_csv
from attitude_nmpc.target.build import DEFAULT_OPTIMIZATION, TargetError
from attitude_nmpc.target.stack import StackAnalysisError

DESCRIPTION = f"""\
Generate the float controller, cross-build it and the example firmware (examples/firmware/)
for the Cortex-M4F with cmake/arm-none-eabi-cortex-m4f.cmake, run the firmware's `paper`
closed loop in qemu-system-arm -M mps2-an386 -icount shift=0, and report: instructions per
step (mean, max; QEMU counts instructions, not cycles), flash (text + rodata of the
library), RAM (data + bss + the caller-owned workspace), the worst-case stack of
<name>_step (-fstack-usage over its call tree), and that no double-precision soft-float
routine (__aeabi_d*) and no malloc/free is linked; then the worst case per scenario
(--scenarios, default {", ".join(target_report.REPORT_SCENARIOS)}: mean, median and slowest step, and
<name>_prepare and <name>_feedback timed apart; and the 3 slowest steps with the work each
one did against the step's budget of the [rti] table, and the slowest step against the
instruction envelope of the work budget that `attitude-nmpc design` prints; --setpoints
adds a set-point file's closed loop). Goals (a benchmark, reported, not enforced): mean <=
{target_report.GOAL_INSTRUCTIONS_MEAN:,} instructions per step, the slowest step of each
scenario <= {target_report.GOAL_INSTRUCTIONS_MAX:,}, flash <=
{target_report.GOAL_FLASH // 1024} KiB, RAM <= {target_report.GOAL_RAM // 1024} KiB, stack
<= {target_report.GOAL_STACK // 1024} KiB. Needs arm-none-eabi-gcc with newlib, cmake and
qemu-system-arm (Debian: gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)."""

EPILOG = """\
exit status: 0 report written (whether or not the goals are met), 1 the build, the run or
a measurement failed or a tool is missing, 2 bad configuration or option."""


OPTIMIZATIONS = ("-O2", "-O3", "-Os")


def _optimization(text: str) -> str:
    """-O2, -O3 or -Os, also written without the dash (`--optimization O3`: argparse takes a
    separate `-O3` for an option of its own)."""
    level = text if text.startswith("-") else f"-{text}"
    if level not in OPTIMIZATIONS:
        raise argparse.ArgumentTypeError(f"expected one of O2, O3, Os, got {text!r}")
    return level


def _scenario_list(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in SCENARIO_NAMES]
    if not names or unknown:
        raise argparse.ArgumentTypeError(f"expected names among {', '.join(SCENARIO_NAMES)}, "
                                         f"got {text!r}")
    return names


def add_parser(subparsers) -> None:
    p = config_command(subparsers, "target-report", "footprint on a Cortex-M4F (QEMU)",
                       DESCRIPTION, EPILOG)
    p.add_argument("--out", metavar="DIR",
                   help="keep the generated controller, the build and the firmware's output "
                        "here, and write target_report.json (default: a temporary folder)")
    p.add_argument("--json", action="store_true",
                   help="print the report as JSON instead of the table")
    p.add_argument("--name", metavar="NAME",
                   help="C prefix of the controller (default: the configuration's name)")
    p.add_argument("--optimization", type=_optimization, default=DEFAULT_OPTIMIZATION,
                   metavar="LEVEL",
                   help="compiler optimization of the build: O2, O3 or Os (with its dash, "
                        f"--optimization=-O3; default: {DEFAULT_OPTIMIZATION.lstrip('-')})")
    add_samples_option(p, help="closed-loop samples run (default: the paper scenario's 1500)")
    p.add_argument("--timeout", type=positive_number, default=300.0, metavar="SECONDS",
                   help="time limit of the QEMU run (default: 300)")
    p.add_argument("--scenarios", type=_scenario_list, metavar="LIST",
                   default=target_report.REPORT_SCENARIOS,
                   help="comma-separated scenarios whose worst case is measured, the figures "
                        "on the first (default: " + ",".join(target_report.REPORT_SCENARIOS) +
                        ")")
    p.add_argument("--setpoints", metavar="FILE",
                   help="also measure the closed loop on a set-point file (the format of "
                        "`simulate --setpoints`: t,phi_d,theta_d,psi_d in s and rad), after "
                        "the scenarios of --scenarios")
    p.set_defaults(run=run)


def run(args) -> int:
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        return error("target-report", f"{out} exists and is not a directory")
    scenarios = tuple(args.scenarios)
    if args.setpoints:
        try:
            scenarios += (from_csv(args.setpoints, config),)
        except SetpointError as exc:
            return error("target-report", str(exc))
    try:
        report = target_report.target_report(config, out, name=args.name,
                                             optimization=args.optimization,
                                             steps=args.samples, timeout=args.timeout,
                                             scenarios=scenarios)
    except GenerateError as exc:
        return error("target-report", str(exc))
    except (TargetError, StackAnalysisError) as exc:
        return failed("target-report", str(exc))
    except OSError as exc:
        return failed("target-report", f"{exc.filename or ''}: {exc.strerror or exc}")
    data = report.as_json()
    if out is not None:
        (out / "target_report.json").write_text(json.dumps(data, indent=2) + "\n",
                                                encoding="utf-8")
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(target_report.format_report(report))
    return EXIT_OK
