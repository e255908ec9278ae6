"""Robustness campaign: Monte Carlo closed loops of the generated C controller (c-rti)
against the simulated vehicle, each run with its own vehicle, sensors and set points.

Every run draws from its own seeded generator: numpy's SeedSequence(seed, spawn_key=(i,)) is
the i-th child of SeedSequence(seed), so run i is reproducible alone (`draw_run(config, seed,
i, steps)`) and the results do not depend on how the runs are spread over workers. A run
draws, in this order:
  * an inertia mismatch per axis, uniform in [0.7, 1.3] (the true J_i = factor_i J_i): the
    +-30 % of the issue, a rough inertia estimate from a CAD model or a payload change;
  * gyro noise, a standard deviation uniform in [0, 0.01] rad/s: a MEMS gyro's white noise
    (about 0.01 deg/s/sqrt(Hz), 2e-4 rad/s/sqrt(Hz), i.e. 1.5e-3 rad/s over a 50 Hz band)
    with motor vibration that multiplies it several times;
  * angle noise, uniform in [0, 1e-3] rad (0.06 deg): the scatter of an attitude estimator's
    roll and pitch, from a good EKF (1e-4 rad) to a plain complementary filter;
  * a one-sample input delay (torque applied a sample late) with probability 1/2;
  * the seed of the plant's measurement noise;
  * a set-point sequence: piecewise constant, each set point held a uniform 10..100 samples
    (0.1-1 s at 10 ms), roll and pitch uniform within +-90 % of the angle limit, yaw within
    +-YAW_RANGE.
A run is diverged when it could not go on (the vehicle reached |theta| = 90 deg, or the
controller gave no usable torque) or when the true |phi| or |theta| exceeded DIVERGENCE_ANGLE
or the state became non-finite. Constraint violations are counted on the true plant state and
the applied torque, as metrics.py does for one run (relative tolerance 1e-6).

The campaign report (a dict, written as campaign.json by campaign_report.py) has no timing
fields: the same seed, runs and steps give an identical report, for any number of workers.
"""
from __future__ import annotations

import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context

import numpy as np
from tqdm import tqdm

from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import ClosedLoopError, run_closed_loop
from attitude_nmpc.config import Config
from attitude_nmpc.simulation.metrics import BOUNDED, compute_metrics
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import PAPER_YAW_AMPLITUDE, Scenario

INERTIA_RANGE = (0.7, 1.3)  # factor on each J_i
GYRO_NOISE_MAX = 0.01  # rad/s, standard deviation
ANGLE_NOISE_MAX = 1e-3  # rad, standard deviation
DELAY_PROBABILITY = 0.5
TILT_FRACTION = 0.9  # roll and pitch set points within +-90 % of the angle limit
YAW_RANGE = PAPER_YAW_AMPLITUDE  # rad: yaw set points within +-30 deg, as the paper scenario
HOLD_RANGE = (0.1, 1.0)  # s, each set point is held between these (in whole samples)
DIVERGENCE_ANGLE = math.radians(45.0)
DEFAULT_STEPS = 1500  # 15 s per run, as the paper's scenario
PERCENTILES = (5, 25, 50, 75, 95)


@dataclass(frozen=True)
class RunDraw:
    """What run `index` of a campaign drew: its vehicle, its sensors and its set points."""

    index: int
    plant: PlantOptions
    times: tuple[float, ...]  # s, when each set point starts (times[0] = 0)
    setpoints: tuple[tuple[float, float, float], ...]  # rad, phi_d theta_d psi_d

    def scenario(self, config: Config, steps: int) -> Scenario:
        return Scenario(f"campaign run {self.index}", config.controller.sample_time,
                        np.array(self.times), np.array(self.setpoints), steps)

    def parameters(self) -> dict:
        p = self.plant
        return {"inertia_mismatch": list(p.inertia_mismatch), "gyro_noise": p.gyro_noise,
                "angle_noise": p.angle_noise, "input_delay": p.input_delay,
                "noise_seed": p.seed,
                "setpoints": [[t, *eta_d] for t, eta_d in zip(self.times, self.setpoints)]}


def draw_run(config: Config, seed: int, index: int, steps: int) -> RunDraw:
    """The draws of run `index` (see the module docstring for what and in which order)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
    inertia = tuple(float(f) for f in rng.uniform(*INERTIA_RANGE, size=3))
    gyro_noise = float(rng.uniform(0.0, GYRO_NOISE_MAX))
    angle_noise = float(rng.uniform(0.0, ANGLE_NOISE_MAX))
    input_delay = bool(rng.random() < DELAY_PROBABILITY)
    noise_seed = int(rng.integers(0, 2**31))
    dt = config.controller.sample_time
    shortest, longest = (max(1, round(h / dt)) for h in HOLD_RANGE)
    tilt = TILT_FRACTION * config.constraints.angle_max
    times, setpoints, k = [], [], 0
    while k < steps:
        times.append(k * dt)
        setpoints.append((float(rng.uniform(-tilt, tilt)), float(rng.uniform(-tilt, tilt)),
                          float(rng.uniform(-YAW_RANGE, YAW_RANGE))))
        k += int(rng.integers(shortest, longest + 1))
    plant = PlantOptions(inertia_mismatch=inertia, gyro_noise=gyro_noise,
                         angle_noise=angle_noise, input_delay=input_delay, seed=noise_seed)
    return RunDraw(index, plant, tuple(times), tuple(setpoints))


def run_one(config: Config, controller, draw: RunDraw, steps: int) -> dict:
    """One closed loop of the draw; its results (no timing)."""
    failure = None
    try:
        trajectory = run_closed_loop(config, controller,
                                     draw.scenario(config, steps), steps, draw.plant,
                                     progress=False)
    except ClosedLoopError as exc:
        trajectory, failure = exc.trajectory, str(exc)
    result = {"index": draw.index, "parameters": draw.parameters(),
              "steps_completed": trajectory.steps, "failure": failure}
    if trajectory.steps == 0:
        return {**result, "diverged": True, "max_abs_tilt_deg": None,
                "constraint_violations": {b: 0 for b in BOUNDED},
                "max_constraint_ratio": {b: None for b in BOUNDED}, "status_counts": {},
                "rms_angle_error_deg": None, "rms_tilt_error_deg": None}
    metrics = compute_metrics(trajectory, config)
    tilt = np.abs(trajectory.eta[:, :2])
    finite = bool(np.all(np.isfinite(trajectory.eta)) and np.all(np.isfinite(trajectory.omega))
                  and np.all(np.isfinite(trajectory.final_state)))
    error = trajectory.eta - trajectory.eta_d
    codes, counts = np.unique(trajectory.status, return_counts=True)
    return {
        **result,
        "diverged": bool(failure is not None or not finite
                         or np.max(tilt) > DIVERGENCE_ANGLE
                         or np.max(np.abs(trajectory.final_state[:2])) > DIVERGENCE_ANGLE),
        "max_abs_tilt_deg": metrics["max_abs_angle_deg"],
        "constraint_violations": metrics["constraint_violations"],
        "max_constraint_ratio": metrics["max_constraint_ratio"],
        "status_counts": {str(c): int(n) for c, n in zip(codes.tolist(), counts.tolist())},
        "rms_angle_error_deg": metrics["rms_angle_error_deg"],
        # roll and pitch together: sqrt(mean over steps of (e_phi^2 + e_theta^2) / 2)
        "rms_tilt_error_deg": math.degrees(math.sqrt(float(np.mean(error[:, :2] ** 2)))),
    }


# -- workers ------------------------------------------------------------------------------
_worker: dict = {}


def _make_controllers(config: Config, precision: str, build_root,
                      delay_compensation: bool) -> dict:
    """The controller of each kind of run (input_delay False/True): with
    delay_compensation, the delayed runs get one configured with input_delay_steps = 1."""
    # cffi and the build only when running
    from attitude_nmpc.controllers.c_rti import CRtiController
    plain = CRtiController(config, precision=precision, build_root=build_root)
    if not delay_compensation:
        return {False: plain, True: plain}
    return {False: plain, True: CRtiController(config.with_changes(input_delay_steps=1),
                                               precision=precision, build_root=build_root)}


def _start_worker(config: Config, precision: str, build_root, steps: int,
                  delay_compensation: bool) -> None:
    """In each worker process: load the controllers once (the libraries are already built)."""
    _worker.update(config=config, steps=steps, controllers=_make_controllers(
        config, precision, build_root, delay_compensation))


def _run_in_worker(draw: RunDraw) -> dict:
    controller = _worker["controllers"][draw.plant.input_delay]
    return run_one(_worker["config"], controller, draw, _worker["steps"])


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_campaign(config: Config, runs: int, seed: int = 0, steps: int = DEFAULT_STEPS,
                 workers: int | None = None, precision: str = "double", build_root=None,
                 progress: bool | None = None, delay_compensation: bool = False) -> dict:
    """The campaign report. workers: processes (default: all cores); 1 runs in this process.
    progress: a tqdm bar on stderr (None: only when stderr is a terminal).
    delay_compensation: the delay is known, and the delayed runs' controller compensates it
    (input_delay_steps = 1); by default it is not modeled."""
    if runs < 1 or steps < 1:
        raise ValueError(f"runs and steps must be >= 1, got {runs} and {steps}")
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    draws = [draw_run(config, seed, i, steps) for i in range(runs)]
    # Built here, once (cached by the hash of its sources): the workers only load it.
    controllers = _make_controllers(config, precision, build_root, delay_compensation)
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=runs, disable=not show, unit="run", file=sys.stderr,
               desc=f"campaign {config.name}")
    results: list[dict | None] = [None] * runs
    try:
        if workers == 1:
            for draw in draws:
                results[draw.index] = run_one(config, controllers[draw.plant.input_delay],
                                              draw, steps)
                bar.update()
        else:
            # spawn: fresh interpreters, whatever threads this process runs (tqdm's monitor)
            with ProcessPoolExecutor(max_workers=min(workers, runs), mp_context=get_context(
                    "spawn"), initializer=_start_worker,
                    initargs=(config, precision, build_root, steps,
                              delay_compensation)) as pool:
                futures = {pool.submit(_run_in_worker, draw): draw.index for draw in draws}
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    bar.update()
    finally:
        bar.close()
    return {
        "config": config.name,
        "controller": "c-rti",
        "precision": precision,
        "delay_compensation": delay_compensation,
        "seed": seed,
        "runs": runs,
        "steps": steps,
        "sample_time": config.controller.sample_time,
        "draws": {"inertia_mismatch": list(INERTIA_RANGE), "gyro_noise_max": GYRO_NOISE_MAX,
                  "angle_noise_max": ANGLE_NOISE_MAX, "input_delay_probability":
                  DELAY_PROBABILITY, "tilt_setpoint_max": TILT_FRACTION *
                  config.constraints.angle_max, "yaw_setpoint_max": YAW_RANGE,
                  "hold_s": list(HOLD_RANGE)},
        "divergence_angle_deg": math.degrees(DIVERGENCE_ANGLE),
        "aggregate": aggregate(results),
        "runs_detail": results,
    }


def _percentiles(values) -> dict | None:
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if values.size == 0:
        return None
    spread = {f"p{p}": float(np.percentile(values, p)) for p in PERCENTILES}
    return {**spread, "min": float(values.min()), "max": float(values.max()),
            "mean": float(values.mean())}


def aggregate(results: list[dict]) -> dict:
    """Totals over the runs: divergences, violations per bound, statuses, RMS errors."""
    total_steps = sum(r["steps_completed"] for r in results)
    status_steps: dict[int, int] = {}
    for r in results:
        for code, n in r["status_counts"].items():
            status_steps[int(code)] = status_steps.get(int(code), 0) + n
    codes = sorted(set(s.code for s in statuses.STATUSES) | set(status_steps))
    violations = {}
    for bound in BOUNDED:
        ratios = [r["max_constraint_ratio"][bound] for r in results
                  if r["max_constraint_ratio"][bound] is not None]
        violations[bound] = {
            "runs": sum(1 for r in results if r["constraint_violations"][bound] > 0),
            "steps": sum(r["constraint_violations"][bound] for r in results),
            "max_ratio": max(ratios) if ratios else None}
    return {
        "runs_diverged": sum(1 for r in results if r["diverged"]),
        "diverged_runs": [r["index"] for r in results if r["diverged"]],
        "steps": total_steps,
        "constraint_violations": violations,
        "status_distribution": {
            str(c): {"steps": status_steps.get(c, 0),
                     "fraction": status_steps.get(c, 0) / total_steps if total_steps else 0.0,
                     "runs": sum(1 for r in results if r["status_counts"].get(str(c), 0)),
                     "message": statuses.status_message(c)} for c in codes},
        "rms_tilt_error_deg": _percentiles(r["rms_tilt_error_deg"] for r in results),
        "rms_yaw_error_deg": _percentiles(r["rms_angle_error_deg"][2] for r in results
                                          if r["rms_angle_error_deg"] is not None),
    }
