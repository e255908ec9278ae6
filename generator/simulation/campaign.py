"""Robustness campaign: Monte Carlo closed loops of the generated C controller (c-rti)
against the simulated vehicle, each run with its own vehicle, actuators, sensors, disturbance
and set points.

Every run draws from its own seeded generator: numpy's SeedSequence(seed, spawn_key=(i,)) is
the i-th child of SeedSequence(seed), so run i is reproducible alone (`draw_run(config, seed,
i, steps)`) and the results do not depend on how the runs are spread over workers (a local
process pool or a Dask cluster, campaign_workers.py). A run draws, in this order:
  * an inertia mismatch per axis, uniform in [0.7, 1.3] (the true J_i = factor_i J_i): the
    +-30 % of the issue, a rough inertia estimate from a CAD model or a payload change;
  * gyro noise, a standard deviation uniform in [0, 0.01] rad/s: a MEMS gyro's white noise
    (about 0.01 deg/s/sqrt(Hz), 2e-4 rad/s/sqrt(Hz), i.e. 1.5e-3 rad/s over a 50 Hz band)
    with motor vibration that multiplies it several times;
  * angle noise, uniform in [0, 1e-3] rad (0.06 deg): the scatter of an attitude estimator's
    roll and pitch, from a good EKF (1e-4 rad) to a plain complementary filter;
  * a one-sample input delay (torque applied a sample late) with probability 1/2;
  * the seed of the plant's measurement noise;
  * the time constant of a first-order actuator lag, uniform in `lag_range` (default 0..30 ms:
    a brushless motor and propeller's speed response, which the controllers do not model;
    with an [actuator] table, LAG_RATIO_RANGE times the modeled one, `configured_lag`);
  * whether the run is an overload run (probability `overload_share`);
  * a constant body torque d (centre-of-gravity offset, a weaker motor): three uniforms
    r_i in [-1, 1], d_i = r_i torque_max_i of the [disturbance] table, or in an overload run
    d_i = 1.5 sign(r_i) torque_max_i, every axis at 1.5x the bound (where the design stops
    holding). Without a [disturbance] table d = 0 and no run is an overload run;
  * a set-point sequence: piecewise constant, each set point held a uniform 1..3 s (in whole
    samples), roll and pitch uniform within +-90 % of the angle limit, yaw within
    +-YAW_RANGE.
A run is diverged when it could not go on (the vehicle reached |theta| = 90 deg, or the
controller gave no usable torque) or when the true |phi| or |theta| exceeded DIVERGENCE_ANGLE
or the state became non-finite. A run has failed when it diverged, or left a limit by more
than FAILURE_LIMIT_RATIO times (on the true plant), or ended a hold of at least
OFFSET_MIN_HOLD more than FAILURE_OFFSET off its set point: a vehicle that spins in yaw or
rides far beyond its rate limit within 45 deg is lost as well, and the verdict counts it. Constraint violations are counted on the true plant state and
the applied torque, as metrics.py does for one run (relative tolerance 1e-6); with the lag,
the torque acting on the body stays between applied torques (plant.py), so the applied torque
bounds it. The steady-state offset of a hold is |mean of eta - eta_d| over its last
OFFSET_WINDOW, per axis, for every hold that lasted at least OFFSET_MIN_HOLD: a yaw step of up
to 60 deg still settles during the first second (a mean error of 0.9 deg over 0.5-1.0 s after
it, 0.02 deg over 1.0-1.5 s, docs/method.md §11.1), so the last 0.5 s of a shorter hold is not
a steady state.

The campaign report (a dict, written as campaign.json by campaign_report.py) has no timing
fields: the same seed, runs and steps give an identical report, for any number of workers and
on a Dask cluster. `aggregate` sums the runs whose disturbance is within the configured bound,
`aggregate_overload` the overload runs (None when there are none), each with its divergences,
offsets, worst constraint ratio and the largest actuator lag below every divergence.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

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
LAG_RANGE = (0.0, 0.03)  # s, actuator time constant
# with an [actuator] table: the true time constant over the modeled one (issue 25's 0.5-2x)
LAG_RATIO_RANGE = (0.5, 2.0)
OVERLOAD_SHARE = 0.1  # share of the runs with the disturbance at OVERLOAD_FACTOR x its bound
OVERLOAD_FACTOR = 1.5
TILT_FRACTION = 0.9  # roll and pitch set points within +-90 % of the angle limit
YAW_RANGE = PAPER_YAW_AMPLITUDE  # rad: yaw set points within +-30 deg, as the paper scenario
HOLD_RANGE = (1.0, 3.0)  # s, each set point is held between these (in whole samples)
OFFSET_WINDOW = 0.5  # s: the steady-state offset is the mean error over a hold's last 0.5 s
OFFSET_MIN_HOLD = 1.5  # s: holds shorter than this have no steady state (module docstring)
DIVERGENCE_ANGLE = math.radians(45.0)
FAILURE_LIMIT_RATIO = 1.5  # a run beyond 1.5x an angle, rate or torque limit has failed
FAILURE_OFFSET = 1.0  # deg: so has one that ends a hold more than this off its set point
FAILURE_REASONS = ("diverged", "limit", "offset")
AXIS_NAMES = ("phi", "theta", "psi")
LAG_BINS = 4  # equal bands of the drawn actuator lag in which the failed runs are counted
DEFAULT_STEPS = 1500  # 15 s per run, as the paper's scenario
PERCENTILES = (5, 25, 50, 75, 95)


@dataclass(frozen=True)
class DrawRanges:
    """The ranges a campaign draws from that the command line can change."""

    lag_range: tuple[float, float] = LAG_RANGE  # s
    overload_share: float = OVERLOAD_SHARE
    # s: the modeled time constant the lag range is a ratio of (None: not drawn as a ratio);
    # the report gives the lag margin as a ratio of it
    configured_lag: float | None = None

    def __post_init__(self):
        lo, hi = (float(v) for v in self.lag_range)
        if not (math.isfinite(hi) and 0 <= lo <= hi):
            raise ValueError(f"the actuator lag range must be 0 <= min <= max (s), got "
                             f"{self.lag_range!r}")
        object.__setattr__(self, "lag_range", (lo, hi))
        if not 0 <= self.overload_share <= 1:
            raise ValueError(f"the overload share must be within [0, 1], got "
                             f"{self.overload_share!r}")


@dataclass(frozen=True)
class RunDraw:
    """What run `index` of a campaign drew: its vehicle, its sensors and its set points."""

    index: int
    plant: PlantOptions
    overload: bool  # the disturbance is OVERLOAD_FACTOR x the configured bound
    times: tuple[float, ...]  # s, when each set point starts (times[0] = 0)
    setpoints: tuple[tuple[float, float, float], ...]  # rad, phi_d theta_d psi_d

    def scenario(self, config: Config, steps: int) -> Scenario:
        return Scenario(f"campaign run {self.index}", config.controller.sample_time,
                        np.array(self.times), np.array(self.setpoints), steps)

    def parameters(self) -> dict:
        p = self.plant
        return {"inertia_mismatch": list(p.inertia_mismatch), "gyro_noise": p.gyro_noise,
                "angle_noise": p.angle_noise, "input_delay": p.input_delay,
                "noise_seed": p.seed, "actuator_lag": p.actuator_lag,
                "disturbance": list(p.disturbance), "disturbance_overload": self.overload,
                "setpoints": [[t, *eta_d] for t, eta_d in zip(self.times, self.setpoints)]}


def configured_lag(config: Config) -> float | None:
    """s: the [actuator] table's time constant (the largest of per-axis values; the plant's
    lag is one for all axes), None without the table."""
    actuator = config.actuator
    if actuator is None:
        return None
    return float(np.max(np.asarray(actuator.time_constant, dtype=float)))


def disturbance_bound(config: Config) -> np.ndarray:
    """N m per axis: the [disturbance] table's torque_max, zero without the table."""
    if config.disturbance is None:
        return np.zeros(3)
    return np.array(config.disturbance.torque_max, dtype=float)


def draw_run(config: Config, seed: int, index: int, steps: int,
             ranges: DrawRanges = DrawRanges()) -> RunDraw:
    """The draws of run `index` (see the module docstring for what and in which order)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
    inertia = tuple(float(f) for f in rng.uniform(*INERTIA_RANGE, size=3))
    gyro_noise = float(rng.uniform(0.0, GYRO_NOISE_MAX))
    angle_noise = float(rng.uniform(0.0, ANGLE_NOISE_MAX))
    input_delay = bool(rng.random() < DELAY_PROBABILITY)
    noise_seed = int(rng.integers(0, 2**31))
    lag = float(rng.uniform(*ranges.lag_range))
    bound = disturbance_bound(config)
    overload = bool(rng.random() < ranges.overload_share) and bool(np.any(bound > 0))
    r = rng.uniform(-1.0, 1.0, size=3)
    d = OVERLOAD_FACTOR * np.sign(r) * bound if overload else r * bound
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
                         angle_noise=angle_noise, input_delay=input_delay, seed=noise_seed,
                         disturbance=tuple(float(v) for v in d), actuator_lag=lag)
    return RunDraw(index, plant, overload, tuple(times), tuple(setpoints))


def steady_state_offsets(trajectory, times, sample_time: float) -> list[list[float]]:
    """deg, per hold that lasted at least OFFSET_MIN_HOLD within the completed steps:
    |mean of eta - eta_d| over its last OFFSET_WINDOW, per axis."""
    window = round(OFFSET_WINDOW / sample_time)
    shortest = round(OFFSET_MIN_HOLD / sample_time)
    starts = [round(t / sample_time) for t in times]
    ends = starts[1:] + [trajectory.steps]
    error = trajectory.eta - trajectory.eta_d  # yaw unwrapped: a spin stays visible
    offsets = []
    for start, end in zip(starts, ends):
        end = min(end, trajectory.steps)
        if end - start >= shortest:
            offsets.append(np.degrees(np.abs(np.mean(error[end - window:end], axis=0))).tolist())
    return offsets


def failure_reasons(result: dict) -> list[str]:
    """Why a run has failed (FAILURE_REASONS; empty: it has not)."""
    reasons = []
    if result["diverged"]:
        reasons.append("diverged")
    worst = result["worst_constraint"]
    if worst is not None and worst["ratio"] > FAILURE_LIMIT_RATIO:
        reasons.append("limit")
    offset = result["max_steady_state_offset_deg"]
    if offset is not None and offset > FAILURE_OFFSET:
        reasons.append("offset")
    return reasons


def with_verdict(result: dict) -> dict:
    reasons = failure_reasons(result)
    return {**result, "failed": bool(reasons), "failure_reasons": reasons}


def run_one(config: Config, controller, draw: RunDraw, steps: int, motors=None) -> dict:
    """One closed loop of the draw; its results (no timing). motors: the MotorOptions of the
    motor-level plant (None: the body-torque plant)."""
    return run_result(config, draw, *fly(config, controller, draw, steps, motors))


def fly(config: Config, controller, draw: RunDraw, steps: int, motors=None):
    """The closed loop of the draw: (its Trajectory, up to where it stopped; the reason it
    stopped, None when it ran all the steps)."""
    try:
        return run_closed_loop(config, controller, draw.scenario(config, steps), steps,
                               draw.plant, progress=False, motors=motors), None
    except ClosedLoopError as exc:
        return exc.trajectory, str(exc)


def run_result(config: Config, draw: RunDraw, trajectory, failure: str | None) -> dict:
    """A run's results (no timing) from its closed loop (fly)."""
    result = {"index": draw.index, "overload": draw.overload, "parameters": draw.parameters(),
              "steps_completed": trajectory.steps, "failure": failure}
    if trajectory.steps == 0:
        return with_verdict({**result, "diverged": True, "max_abs_tilt_deg": None,
                "constraint_violations": {b: 0 for b in BOUNDED},
                "max_constraint_ratio": {b: None for b in BOUNDED},
                "worst_constraint": None, "status_counts": {}, "status_shares": {},
                "rms_angle_error_deg": None, "rms_tilt_error_deg": None,
                "steady_state_offset_deg": None, "max_steady_state_offset_deg": None,
                **settled_and_motors(None)})
    metrics = compute_metrics(trajectory, config)
    tilt = np.abs(trajectory.eta[:, :2])
    finite = bool(np.all(np.isfinite(trajectory.eta)) and np.all(np.isfinite(trajectory.omega))
                  and np.all(np.isfinite(trajectory.final_state)))
    error = trajectory.eta - trajectory.eta_d
    codes, counts = np.unique(trajectory.status, return_counts=True)
    ratios = metrics["max_constraint_ratio"]
    worst = max(BOUNDED, key=lambda b: ratios[b])
    offsets = steady_state_offsets(trajectory, draw.times, config.controller.sample_time)
    per_axis = np.max(offsets, axis=0).tolist() if offsets else None
    return with_verdict({
        **result,
        "diverged": bool(failure is not None or not finite
                         or np.max(tilt) > DIVERGENCE_ANGLE
                         or np.max(np.abs(trajectory.final_state[:2])) > DIVERGENCE_ANGLE),
        "max_abs_tilt_deg": metrics["max_abs_angle_deg"],
        "constraint_violations": metrics["constraint_violations"],
        "max_constraint_ratio": ratios,
        "worst_constraint": {"bound": worst, "ratio": ratios[worst]},
        "status_counts": {str(c): int(n) for c, n in zip(codes.tolist(), counts.tolist())},
        "status_shares": {str(c): int(n) / trajectory.steps
                          for c, n in zip(codes.tolist(), counts.tolist())},
        "rms_angle_error_deg": metrics["rms_angle_error_deg"],
        # roll and pitch together: sqrt(mean over steps of (e_phi^2 + e_theta^2) / 2)
        "rms_tilt_error_deg": math.degrees(math.sqrt(float(np.mean(error[:, :2] ** 2)))),
        # deg: the largest offset of any held set point, per axis (phi, theta, psi)
        "steady_state_offset_deg": per_axis,
        "max_steady_state_offset_deg": max(per_axis) if per_axis else None,
        **settled_and_motors(metrics),
    })


def run_campaign(config: Config, runs: int, seed: int = 0, steps: int = DEFAULT_STEPS,
                 workers: int | None = None, precision: str = "double", build_root=None,
                 progress: bool | None = None, delay_compensation: bool = False,
                 ranges: DrawRanges = DrawRanges(), scheduler: str | None = None,
                 controller: str = "c-rti", motors=None) -> dict:
    """The campaign report. workers: processes of the local pool (default: all cores; 1 runs
    in this process); scheduler: the address of a Dask scheduler that runs the runs instead.
    progress: a tqdm bar on stderr (None: only when stderr is a terminal).
    delay_compensation: the delay is known: every run's controller has input_delay_steps
    matching the delay it drew (1 with the delay, 0 without); by default it is not modeled.
    controller: "c-rti" or "pid" (the firmware's PID, which runs in the firmware's loop: the
    runs' drawn delay does not apply to it); motors: the MotorOptions of the motor-level
    plant (None: the body-torque plant; pid needs it)."""
    # the execution stage (cffi, Dask) only when running
    from attitude_nmpc.simulation import campaign_workers
    if runs < 1 or steps < 1:
        raise ValueError(f"runs and steps must be >= 1, got {runs} and {steps}")
    workers = campaign_workers.default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    draws = [draw_run(config, seed, i, steps, ranges) for i in range(runs)]
    setup = campaign_workers.WorkerSetup(config, precision, build_root, steps,
                                         delay_compensation, controller, motors)
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=runs, disable=not show, unit="run", file=sys.stderr,
               desc=f"campaign {config.name}")
    results: list[dict | None] = [None] * runs
    try:
        for result in campaign_workers.run_draws(setup, draws, workers, scheduler):
            results[result["index"]] = result
            bar.update()
    finally:
        bar.close()
    bound = disturbance_bound(config)
    within = [r for r in results if not r["overload"]]
    overload = [r for r in results if r["overload"]]
    return {
        "config": config.name,
        "controller": controller,
        "plant": "torque" if motors is None else {"motors": {"time_constant":
                                                             motors.time_constant}},
        "precision": precision,
        "delay_compensation": delay_compensation,
        "seed": seed,
        "runs": runs,
        "steps": steps,
        "sample_time": config.controller.sample_time,
        "draws": {"inertia_mismatch": list(INERTIA_RANGE), "gyro_noise_max": GYRO_NOISE_MAX,
                  "angle_noise_max": ANGLE_NOISE_MAX, "input_delay_probability":
                  DELAY_PROBABILITY, "actuator_lag_s": list(ranges.lag_range),
                  "configured_lag_s": ranges.configured_lag,
                  "disturbance_max": bound.tolist(),
                  "overload_share": ranges.overload_share if np.any(bound > 0) else 0.0,
                  "overload_factor": OVERLOAD_FACTOR,
                  "tilt_setpoint_max": TILT_FRACTION * config.constraints.angle_max,
                  "yaw_setpoint_max": YAW_RANGE, "hold_s": list(HOLD_RANGE),
                  "offset_window_s": OFFSET_WINDOW, "offset_min_hold_s": OFFSET_MIN_HOLD},
        "divergence_angle_deg": math.degrees(DIVERGENCE_ANGLE),
        "failure": {"limit_ratio": FAILURE_LIMIT_RATIO, "offset_deg": FAILURE_OFFSET},
        "aggregate": aggregate(within, ranges.configured_lag, ranges.lag_range),
        "aggregate_overload": (aggregate(overload, ranges.configured_lag, ranges.lag_range)
                               if overload else None),
        "runs_detail": results,
    }


def _percentiles(values) -> dict | None:
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if values.size == 0:
        return None
    spread = {f"p{p}": float(np.percentile(values, p)) for p in PERCENTILES}
    return {**spread, "min": float(values.min()), "max": float(values.max()),
            "mean": float(values.mean())}


def lag_margin(results: list[dict], configured: float | None = None) -> dict:
    """s: the smallest actuator lag among the diverged runs (None if none diverged), and the
    largest lag of the runs below it, the largest lag with no divergence up to it. With the
    configured (modeled) time constant, both also as ratios of it: the lag margin."""
    diverged = [r["parameters"]["actuator_lag"] for r in results if r["diverged"]]
    first = min(diverged) if diverged else None
    below = [r["parameters"]["actuator_lag"] for r in results
             if first is None or r["parameters"]["actuator_lag"] < first]
    largest = max(below) if below else None
    margin = {"largest_without_divergence_s": largest, "smallest_diverged_s": first}
    if configured is not None:
        margin["largest_ratio_without_divergence"] = (None if largest is None
                                                      else largest / configured)
        margin["smallest_diverged_ratio"] = None if first is None else first / configured
    return margin


def offset_failures_by_axis(results: list[dict]) -> dict:
    """Per axis, the runs that ended a hold more than FAILURE_OFFSET off on that axis."""
    return {axis: sum(1 for r in results if r["steady_state_offset_deg"] is not None
                      and r["steady_state_offset_deg"][i] > FAILURE_OFFSET)
            for i, axis in enumerate(AXIS_NAMES)}


def failures_by_lag(results: list[dict], lag_range: tuple[float, float] | None,
                    configured: float | None = None) -> list[dict] | None:
    """The failed runs in LAG_BINS equal bands of the drawn lag range (s), with and without
    the input delay: where, in the draws, the controller loses (None when the range is a
    single value: nothing drawn). With the configured (modeled) time constant, each band also
    as ratios of it."""
    if lag_range is None or not lag_range[1] > lag_range[0]:
        return None
    edges = np.linspace(lag_range[0], lag_range[1], LAG_BINS + 1)
    # band k holds edges[k] <= lag < edges[k + 1]; the last one also the range's upper end
    band_of = [min(int(np.searchsorted(edges, r["parameters"]["actuator_lag"], side="right"))
                   - 1, LAG_BINS - 1) for r in results]
    bands = []
    for k in range(LAG_BINS):
        members = [r for r, b in zip(results, band_of) if b == k]
        band = {"lag_s": [float(edges[k]), float(edges[k + 1])],
                **{key: {"runs": sum(1 for r in members
                                     if r["parameters"]["input_delay"] == delayed),
                         "failed": sum(1 for r in members if r["failed"]
                                       and r["parameters"]["input_delay"] == delayed)}
                   for key, delayed in (("with_delay", True), ("without_delay", False))}}
        if configured is not None:
            band["ratio"] = [float(edges[k]) / configured, float(edges[k + 1]) / configured]
        bands.append(band)
    return bands


def aggregate(results: list[dict], configured_lag: float | None = None,
              lag_range: tuple[float, float] | None = None) -> dict:
    """Totals over the runs: failures (by reason, by axis off its set point, by the drawn lag
    and delay), divergences, violations per bound, statuses, RMS errors, steady-state
    offsets, the worst constraint ratio and the actuator lag margin."""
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
    rated = [r for r in results if r["worst_constraint"] is not None]
    worst = max(rated, key=lambda r: r["worst_constraint"]["ratio"], default=None)
    return {
        "runs": len(results),
        "runs_failed": sum(1 for r in results if r["failed"]),
        "failed_runs": [r["index"] for r in results if r["failed"]],
        "failed_by_reason": {reason: sum(1 for r in results if reason in r["failure_reasons"])
                             for reason in FAILURE_REASONS},
        "offset_failed_by_axis": offset_failures_by_axis(results),
        "failed_by_lag": failures_by_lag(results, lag_range, configured_lag),
        "runs_diverged": sum(1 for r in results if r["diverged"]),
        "diverged_runs": [r["index"] for r in results if r["diverged"]],
        # the same split by the input delay the runs drew
        "diverged_by_delay": {
            key: {"runs": sum(1 for r in results if r["parameters"]["input_delay"] == delayed),
                  "diverged": sum(1 for r in results if r["diverged"]
                                  and r["parameters"]["input_delay"] == delayed)}
            for key, delayed in (("without_delay", False), ("with_delay", True))},
        "steps": total_steps,
        "constraint_violations": violations,
        "worst_constraint": None if worst is None else {**worst["worst_constraint"],
                                                        "run": worst["index"]},
        "status_distribution": {
            str(c): {"steps": status_steps.get(c, 0),
                     "fraction": status_steps.get(c, 0) / total_steps if total_steps else 0.0,
                     "runs": sum(1 for r in results if r["status_counts"].get(str(c), 0)),
                     "message": statuses.status_message(c)} for c in codes},
        "rms_tilt_error_deg": _percentiles(r["rms_tilt_error_deg"] for r in results),
        "rms_yaw_error_deg": _percentiles(r["rms_angle_error_deg"][2] for r in results
                                          if r["rms_angle_error_deg"] is not None),
        "steady_state_offset_deg": _percentiles(r["max_steady_state_offset_deg"]
                                                for r in results),
        "actuator_lag": lag_margin(results, configured_lag),
        **aggregate_settled_and_motors(results),
    }


def settled_and_motors(metrics: dict | None) -> dict:
    """A run's settled RMS error per axis and, on the motor-level plant, each motor's
    saturated share (metrics.py); None for a run with no steps."""
    if metrics is None:
        return {"settled_rms_angle_error_deg": None, "motor_saturated_share": None}
    return {"settled_rms_angle_error_deg": metrics["settled_rms_angle_error_deg"],
            "motor_saturated_share": metrics.get("motor_saturated_share")}


def aggregate_settled_and_motors(results: list[dict]) -> dict:
    """Over the runs: the settled RMS error per axis and the motors' saturated shares
    (percentiles over the runs; of the runs' largest motor share)."""
    rms = [r["settled_rms_angle_error_deg"] for r in results
           if r["settled_rms_angle_error_deg"] is not None]
    shares = [r["motor_saturated_share"] for r in results
              if r["motor_saturated_share"] is not None]
    return {
        "settled_rms_deg": {axis: _percentiles(v[i] for v in rms)
                            for i, axis in enumerate(("phi", "theta", "psi"))},
        "motor_saturated_share": None if not shares else {
            "mean": np.mean(shares, axis=0).tolist(),
            "largest_motor": _percentiles(max(v) for v in shares)},
    }
