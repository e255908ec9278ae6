"""Builds and runs the C hardening harness (tests/c/harness/harness.c) on a generated
controller, for test_sanitizers.py and test_valgrind.py.

The harness runs the `paper` and `steps` scenarios closed loop (set points written here from
scenarios.py, a C plant) and its adversarial calls; see the comment at the top of harness.c.
"""
from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.simulation.scenarios import paper, steps

HARNESS = Path(__file__).resolve().parents[1] / "c" / "harness" / "harness.c"
CHECKS_FAILED = 3  # the harness's exit status when one of its checks failed


@dataclass(frozen=True)
class Run:
    returncode: int
    stdout: str
    stderr: str

    def failed_checks(self) -> list[str]:
        return [line for line in self.stdout.splitlines() if line.startswith("FAIL")]

    def loops(self) -> dict[str, str]:
        """Scenario file name -> the rest of its "loop" line ("steps N status c:n ...")."""
        found = {}
        for line in self.stdout.splitlines():
            if line.startswith("loop "):
                _, path, rest = line.split(" ", 2)
                found[Path(path).stem] = rest
        return found


def write_setpoints(config, out_dir: Path) -> list[Path]:
    """One file per built-in scenario: the number of steps, then phi_d theta_d psi_d per step."""
    paths = []
    for scenario in (paper(config), steps(config)):
        rows = scenario.eta_d_sequence(scenario.length)
        path = Path(out_dir) / f"{scenario.name}.txt"
        lines = [str(len(rows))] + [" ".join(repr(float(v)) for v in row) for row in rows]
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        paths.append(path)
    return paths


def build(config, precision: str, out_dir: Path, flags: tuple[str, ...]) -> Path:
    """Generate the controller into out_dir/controller and link the harness with it."""
    source = Path(out_dir) / "controller"
    codegen_rti.generate(config, source, config.name, precision)
    executable = Path(out_dir) / "harness"
    command = [*cbuild.compiler(), *cbuild.STRICT_FLAGS, *flags, f"-I{source}",
               f"-DCONTROLLER={config.name}", f"-DCONTROLLER_UPPER={config.name.upper()}",
               str(HARNESS), *map(str, cbuild.sources(source)), "-lm", "-o", str(executable)]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, f"{' '.join(command)}\n{done.stdout}{done.stderr}"
    return executable


def run(command: list, env=None, timeout: float = 300) -> Run:
    done = subprocess.run([str(c) for c in command], capture_output=True, text=True,
                          env=env, timeout=timeout)
    return Run(done.returncode, done.stdout, done.stderr)
