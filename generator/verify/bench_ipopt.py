"""`attitude-nmpc bench CONFIG --backend ipopt`: host timing of the generated Ipopt
controller's <name>_step, with no Python in the timed loop, next to python-ipopt and the
paper's Table 2.

For each horizon: generate the controller (timed), run its closed loop on the `paper`
scenario through cffi to record the measured states and set points, compile the controller
(timed) and the C harness of every backend (bench_harness.py) that replays them, and run
it: one untimed pass, then every step timed alone with clock_gettime(CLOCK_MONOTONIC). The
replay is the closed loop exactly (the controller is deterministic), which the harness's
statuses confirm. In the same run, python-ipopt (CasADi's nlpsol) is timed on the first
steps of the same scenario; the ratio compares the two on those steps.
"""
from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from attitude_nmpc import statuses
from attitude_nmpc.codegen import ipopt as codegen_ipopt
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.config import Config
from attitude_nmpc.controllers.c_ipopt import CIpoptController
from attitude_nmpc.controllers.python_ipopt import PythonIpoptController
from attitude_nmpc.build.ipopt import IpoptInstallation, system_ipopt
from attitude_nmpc.simulation.metrics import PAPER_TABLE2_MS
from attitude_nmpc.verify.bench_rti import Statistics
from attitude_nmpc.simulation.scenarios import paper
from attitude_nmpc.verify import bench_harness

GOAL_MEAN_MS = 3.0  # issue 6, on this 2-core host (reported, not asserted)
REPEATS = 1  # one controller in the harness: an Ipopt step takes milliseconds


@dataclass(frozen=True)
class HorizonBench:
    N: int
    ipopt_version: str
    generate_s: float
    build_s: float
    steps: int
    c_ms: np.ndarray  # per step, the C harness
    certified: int
    iterations_mean: float
    replay_matches: bool  # the harness's statuses are those of the cffi closed loop
    python_ms: np.ndarray  # per step, python-ipopt on the first steps (may be empty)

    @property
    def ratio(self) -> float | None:
        """python-ipopt's mean step time over the C controller's, on the same steps."""
        n = len(self.python_ms)
        return float(np.mean(self.python_ms) / np.mean(self.c_ms[:n])) if n else None


def bench_horizon(config: Config, steps: int, ipopt_steps: int, ipopt: IpoptInstallation,
                  work: Path) -> HorizonBench:
    name = config.name
    source = work / "controller"
    start = time.perf_counter()
    codegen_ipopt.generate(config, source, name)
    generate_s = time.perf_counter() - start

    controller = CIpoptController(config, build_root=work / "cffi", ipopt=ipopt)
    try:
        trajectory = run_closed_loop(config, controller, paper(config, steps), steps,
                                     progress=False)
    finally:
        controller.close()
    binding = bench_harness.Binding(work_field="nlp_iterations", has_free=True,
                                    flags=tuple(ipopt.flags), libraries=("-lipopt",))
    replayed = bench_harness.replay(name, "double", source, trajectory, work / "harness",
                                    binding, REPEATS)
    ns = replayed.ns[:, 0]

    python_ms = np.zeros(0)
    if ipopt_steps > 0:
        reference = run_closed_loop(config, PythonIpoptController(config),
                                    paper(config, steps), min(ipopt_steps, steps),
                                    progress=False)
        python_ms = reference.solve_us / 1000.0
    return HorizonBench(N=config.controller.horizon_steps, ipopt_version=ipopt.version,
                        generate_s=generate_s, build_s=replayed.build_s, steps=len(ns),
                        c_ms=ns / 1e6,
                        certified=int(np.sum(replayed.status == statuses.CERTIFIED)),
                        iterations_mean=float(np.mean(replayed.work)),
                        replay_matches=replayed.matches(trajectory),
                        python_ms=python_ms)


def bench(config: Config, horizons: list[int] | None = None, steps: int | None = None,
          ipopt_steps: int = 100, ipopt: IpoptInstallation | None = None,
          work_dir=None) -> list[HorizonBench]:
    steps = steps or paper(config).length
    ipopt = ipopt or system_ipopt()
    results = []
    with tempfile.TemporaryDirectory(prefix="attitude_nmpc_bench_ipopt_") as tmp:
        root = Path(work_dir) if work_dir else Path(tmp)
        for N in horizons or [config.controller.horizon_steps]:
            work = root / f"N{N}"
            work.mkdir(parents=True, exist_ok=True)
            results.append(bench_horizon(config.with_changes(horizon_steps=N), steps,
                                         ipopt_steps, ipopt, work))
    return results


def report(results: list[HorizonBench]) -> str:
    lines = []
    for r in results:
        c = Statistics.of(r.c_ms)
        row = lambda label, t: (f"{label:<34} {t.mean:>8.3f} {t.min:>8.3f} {t.max:>8.3f} "
                                f"{t.std:>8.3f} {t.median:>8.3f}")
        lines += [
            f"N = {r.N}: computing time per step [ms] of the generated Ipopt controller "
            f"(Ipopt {r.ipopt_version}), C harness, paper scenario replayed, {r.steps} steps "
            f"(cf. Table 2 of the paper)",
            f"{'':<34} {'Mean':>8} {'Min':>8} {'Max':>8} {'Std':>8} {'Median':>8}",
            row("generated C + Ipopt", c)]
        if len(r.python_ms):
            p = Statistics.of(r.python_ms)
            first = Statistics.of(r.c_ms[:len(r.python_ms)])
            if len(r.python_ms) < r.steps:
                lines.append(row(f"  the same, first {len(r.python_ms)} steps", first))
            lines.append(row(f"python-ipopt, first {len(r.python_ms)} steps", p))
        t = PAPER_TABLE2_MS
        lines.append(f"{'paper (Python + IPOPT), Table 2':<34} {t['mean']:>8.3f} "
                     f"{t['min']:>8.3f} {t['max']:>8.3f} {t['std']:>8.3f} {'-':>8}")
        lines.append(f"  certified {r.certified}/{r.steps}, Ipopt iterations per step "
                     f"{r.iterations_mean:.2f}, generate {r.generate_s:.2f} s, build "
                     f"{r.build_s:.2f} s"
                     + ("" if r.replay_matches else "; replay statuses differ from the "
                        "closed loop!"))
        if r.ratio is not None:
            lines.append(f"  ratio python-ipopt / C (mean, same steps) = {r.ratio:.1f}")
        lines.append(f"  goal mean <= {GOAL_MEAN_MS:g} ms per step: "
                     f"{'met' if c.mean <= GOAL_MEAN_MS else 'not met'} "
                     f"(mean {c.mean:.3f} ms)")
    return "\n".join(lines)
