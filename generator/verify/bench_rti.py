"""Host benchmark of the generated controller's <name>_step, with no Python in the timed loop.

For each precision: generate the controller (timed), run its closed loop on the `paper`
scenario through cffi to record the measured states and set points, compile the controller
(timed: the sources to objects with the project's flags, as a firmware build would) and the C
harness that replays those inputs (bench_harness.py), and run it: one untimed warm-up pass,
then a timed pass through REPEATS identical controllers side by side: each step is taken by
each of them on the same input, timed alone with clock_gettime(CLOCK_MONOTONIC). The replay
reproduces the closed loop exactly and the controllers agree (the controller is
deterministic, which the harness's statuses confirm), so a step's REPEATS measurements time
the same work, back to back, and the statistics are those of each step's fastest one: the
step's own cost, without the preemptions and cache pollution a shared machine adds to some
measurements. The slowest single measurement is reported too.
In the same run, python-ipopt (the paper's method: the full NLP by IPOPT) is timed on the
first steps of the same scenario, for the ratio. The double controller is also timed on the
other WORST_CASE_SCENARIOS (steps, jumps) for the ratio of the slowest step to the median
per scenario, the host's view of the worst case (goal GOAL_MAX_OVER_MEDIAN).
A configuration with `input_delay_steps = 1` or an [actuator] table is benched on the plant it
is for: each torque acts one sample late, through the configured lag (plant_for), as in
target-report's firmware loop.
"""
from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from attitude_nmpc import statuses
from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.config import Config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.controllers.registry import ControllerUnavailable, make_controller
from attitude_nmpc.simulation.scenarios import by_name, paper
from attitude_nmpc.verify import bench_harness
from attitude_nmpc.verify.lockstep_rti import modeled_plant

PRECISIONS = ("double", "float")
GOAL_MEDIAN_US = 10.0  # issue 4, on this 2-core host (reported, not asserted)
GOAL_MAX_US = 50.0
REPEATS = 5  # controllers side by side in the harness: measurements per step
WORST_CASE_SCENARIOS = ("steps", "jumps")  # timed besides paper, double only
GOAL_MAX_OVER_MEDIAN = 4.0  # issue 11: the slowest step of each scenario over its median
HARNESS = bench_harness.Binding(work_field="qp_solves", has_free=False)


@dataclass(frozen=True)
class Statistics:
    """Mean, median, min, max and std of per-step times (in the unit of the values)."""

    mean: float
    median: float
    min: float
    max: float
    std: float

    @staticmethod
    def of(values_us) -> "Statistics":
        v = np.asarray(values_us, dtype=float)
        return Statistics(float(np.mean(v)), float(np.median(v)), float(np.min(v)),
                          float(np.max(v)), float(np.std(v)))


@dataclass(frozen=True)
class PrecisionRun:
    precision: str
    generate_s: float  # codegen_rti.generate
    build_s: float  # cc -c of the controller's sources
    step_us: Statistics  # per step, its fastest pass
    worst_single_us: float  # the slowest step of any pass
    steps: int
    certified: int
    qp_solves_mean: float
    replay_matches: bool  # the harness's statuses are those of the cffi closed loop, and
    # its REPEATS controllers agreed on every step


@dataclass(frozen=True)
class IpoptRun:
    steps: int
    step_us: Statistics | None  # None: python-ipopt is not available
    unavailable: str = ""


@dataclass(frozen=True)
class HorizonRun:
    N: int
    runs: dict[str, PrecisionRun]  # the paper scenario, per precision
    ipopt: IpoptRun
    worst_case: dict[str, PrecisionRun]  # double, per scenario of WORST_CASE_SCENARIOS
    plant_delay: bool  # every closed loop on the plant with the one-sample input delay
    plant_lag: float = 0.0  # s, the plant's actuator lag (the configured one)

    @property
    def ratio(self) -> float | None:
        """python-ipopt's mean step time over the double C controller's."""
        if self.ipopt.step_us is None:
            return None
        return self.ipopt.step_us.mean / self.runs["double"].step_us.mean


def plant_for(config: Config) -> PlantOptions:
    """The plant of the benched closed loops: the one the controller models (the lockstep's,
    lockstep_rti.modeled_plant): with its one-sample delay (input_delay_steps = 1) and its
    [actuator] lag, else the nominal one."""
    return modeled_plant(config)


def time_precision(config: Config, precision: str, steps: int, work: Path,
                   scenario: str = "paper") -> PrecisionRun:
    name = config.name
    source = work / f"{name}_{precision}"
    start = time.perf_counter()
    codegen_rti.generate(config, source, name, precision)
    generate_s = time.perf_counter() - start

    controller = CRtiController(config, precision, build_root=work / "cffi")
    trajectory = run_closed_loop(config, controller, by_name(scenario, config, steps), steps,
                                 plant_for(config), progress=False)
    r = bench_harness.replay(name, precision, source, trajectory,
                             work / f"harness_{precision}_{scenario}", HARNESS, REPEATS)
    return PrecisionRun(precision=precision, generate_s=generate_s, build_s=r.build_s,
                        step_us=Statistics.of(r.ns.min(axis=1) / 1000.0),
                        worst_single_us=float(r.ns.max()) / 1000.0, steps=len(r.ns),
                        certified=int(np.sum(r.status == statuses.CERTIFIED)),
                        qp_solves_mean=float(np.mean(r.work)),
                        replay_matches=r.matches(trajectory))


def time_ipopt(config: Config, steps: int) -> IpoptRun:
    try:
        controller = make_controller("python-ipopt", config)
    except ControllerUnavailable as exc:
        return IpoptRun(steps=0, step_us=None, unavailable=str(exc))
    trajectory = run_closed_loop(config, controller, paper(config, steps), steps,
                                 plant_for(config), progress=False)
    return IpoptRun(steps=trajectory.steps, step_us=Statistics.of(trajectory.solve_us))


def bench(config: Config, horizons: list[int] | None = None, steps: int | None = None,
          ipopt_steps: int = 100, work_dir=None) -> list[HorizonRun]:
    """One HorizonRun per horizon (default: the configuration's)."""
    steps = steps or paper(config).length
    horizons = horizons or [config.controller.horizon_steps]
    results = []
    with tempfile.TemporaryDirectory(prefix="attitude_nmpc_bench_") as tmp:
        root = Path(work_dir) if work_dir else Path(tmp)
        for N in horizons:
            cfg = config.with_changes(horizon_steps=N)
            work = root / f"N{N}"
            work.mkdir(parents=True, exist_ok=True)
            runs = {p: time_precision(cfg, p, steps, work) for p in PRECISIONS}
            ipopt = time_ipopt(cfg, min(ipopt_steps, steps)) if ipopt_steps > 0 else \
                IpoptRun(steps=0, step_us=None, unavailable="not asked for (--ipopt-samples 0)")
            worst_case = {s: time_precision(cfg, "double", steps, work, s)
                          for s in WORST_CASE_SCENARIOS}
            results.append(HorizonRun(N=N, runs=runs, ipopt=ipopt, worst_case=worst_case,
                                      plant_delay=plant_for(cfg).input_delay,
                                      plant_lag=plant_for(cfg).actuator_lag))
    return results


def report(results: list[HorizonRun]) -> str:
    header = (f"{'N':>3} {'precision':<9} {'gen s':>6} {'build s':>7} {'mean':>8} "
              f"{'median':>8} {'min':>8} {'max':>8} {'std':>7} {'certified':>11} "
              f"{'QPs/step':>8} {'worst 1x':>9}")
    delay = (" (the plant with the one-sample delay of input_delay_steps = 1)"
             if any(h.plant_delay for h in results) else "")
    lag = max(h.plant_lag for h in results)
    if lag > 0:
        delay += f" (the plant with the configured actuator lag, {1e3 * lag:g} ms)"
    lines = [f"step time of the generated controller, us: C harness, paper scenario{delay} "
             f"replayed, each step's fastest of {REPEATS} measurements (worst 1x: the slowest "
             f"single one)", header]
    for h in results:
        for p in PRECISIONS:
            r = h.runs[p]
            s = r.step_us
            lines.append(f"{h.N:>3} {p:<9} {r.generate_s:>6.2f} {r.build_s:>7.2f} "
                         f"{s.mean:>8.2f} {s.median:>8.2f} {s.min:>8.2f} {s.max:>8.2f} "
                         f"{s.std:>7.2f} {r.certified:>5}/{r.steps:<5} {r.qp_solves_mean:>8.3f} "
                         f"{r.worst_single_us:>9.1f}"
                         + ("" if r.replay_matches else "  (replay statuses differ!)"))
    lines.append("")
    for h in results:
        if h.ipopt.step_us is None:
            lines.append(f"N = {h.N}: python-ipopt not timed: {h.ipopt.unavailable}")
            continue
        s = h.ipopt.step_us
        lines.append(f"N = {h.N}: python-ipopt on the first {h.ipopt.steps} steps: mean "
                     f"{s.mean:.0f} us, median {s.median:.0f} us, max {s.max:.0f} us; "
                     f"ratio python-ipopt / C (double, mean) = {h.ratio:.0f}")
    for h in results:
        d = h.runs["double"].step_us
        f = h.runs["float"].step_us
        met = lambda s: ("met" if s.median <= GOAL_MEDIAN_US and s.max <= GOAL_MAX_US
                         else "not met")
        lines.append(f"N = {h.N}: goals median <= {GOAL_MEDIAN_US:g} us and max <= "
                     f"{GOAL_MAX_US:g} us: double {met(d)}, float {met(f)}")
    for h in results:
        by_scenario = {"paper": h.runs["double"], **h.worst_case}
        ratios = {s: r.step_us.max / r.step_us.median for s, r in by_scenario.items()}
        lines.append(f"N = {h.N}: max / median per scenario (double; goal <= "
                     f"{GOAL_MAX_OVER_MEDIAN:g}): " + ", ".join(
                         f"{s} {ratios[s]:.2f} (median {r.step_us.median:.2f} us, max "
                         f"{r.step_us.max:.2f} us, certified {r.certified}/{r.steps}"
                         + ("" if r.replay_matches else ", replay statuses differ!") + ")"
                         for s, r in by_scenario.items()))
    return "\n".join(lines)
