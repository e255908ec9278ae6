"""The C harness of `attitude-nmpc bench`, for every backend: c_runtime/bench/bench_main.c,
bound to a generated controller by the bench_config.h that this module renders
(templates/bench/bench_config.h.j2) with the inputs of a closed-loop run.

`replay` compiles the controller's sources to objects as a firmware build would (timed),
builds the harness against them and runs it: one untimed pass, then a timed pass through
`repeats` identical controllers side by side, every step timed alone (bench_main.c). What a
backend's harness reads of its C API is its Binding.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import jinja
from attitude_nmpc.codegen.rti import c_initializer
from attitude_nmpc.resources import c_runtime_dir
from attitude_nmpc.simulation.closed_loop import Trajectory


@dataclass(frozen=True)
class Binding:
    """What the harness needs of a backend's generated C beyond the shared API."""

    work_field: str  # the <name>_info field printed per step, e.g. qp_solves
    has_free: bool  # <name>_free releases what <name>_init allocated
    flags: tuple[str, ...] = ()  # extra compiler flags (include paths)
    libraries: tuple[str, ...] = ()  # extra link arguments, before -lm


@dataclass(frozen=True)
class Replay:
    build_s: float  # cc -c of the controller's sources
    status: np.ndarray  # per step, the first controller's
    work: np.ndarray  # per step, info.<work_field> of the first controller
    agree: np.ndarray  # per step, 1 if every controller returned the same status and torque
    ns: np.ndarray  # steps x repeats, the time of each step by each controller

    def matches(self, trajectory: Trajectory) -> bool:
        """The replay took the closed loop's statuses, and its controllers agreed."""
        return bool(np.array_equal(self.status, trajectory.status) and np.all(self.agree == 1))


def replay(name: str, precision: str, source: Path, trajectory: Trajectory, work: Path,
           binding: Binding, repeats: int) -> Replay:
    """Build the controller in `source` and the harness in `work`, and run the harness on
    the measured states and set points of `trajectory`."""
    cc = cbuild.compiler()
    flags = [*cbuild.STRICT_FLAGS, *cbuild.OPTIMIZATION, *binding.flags]
    objects = work / "objects"
    objects.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    for c_file in cbuild.sources(source):
        cbuild.run_checked([*cc, *flags, f"-I{source}", "-c", str(c_file), "-o",
                            str(objects / (c_file.stem + ".o"))], "the controller build")
    build_s = time.perf_counter() - start

    rows = lambda values: [c_initializer(row, precision, per_line=len(row)) for row in values]
    config_h = jinja.environment().get_template("bench/bench_config.h.j2").render(
        name=name, real=f"{name}_real", steps=trajectory.steps, repeats=repeats,
        work_field=binding.work_field, has_free=int(binding.has_free),
        x=rows(trajectory.x_measured), eta_d=rows(trajectory.eta_d))
    (work / "bench_config.h").write_text(config_h, encoding="utf-8")
    executable = work / "bench"
    cbuild.run_checked([*cc, *flags, f"-I{source}", f"-I{work}",
                        str(c_runtime_dir() / "bench" / "bench_main.c"),
                        *sorted(str(p) for p in objects.glob("*.o")), "-o", str(executable),
                        *binding.libraries, "-lm"], "the harness build")
    table = np.array(cbuild.run_checked([str(executable)], "the benchmark").split(),
                     dtype=np.int64).reshape(-1, 4 + repeats)
    return Replay(build_s=build_s, status=table[:, 1], work=table[:, 2], agree=table[:, 3],
                  ns=table[:, 4:])
