"""One run of a campaign flown again alone, with its trajectory (`attitude-nmpc campaign
--replay-run I`): the run a campaign's summary points at, to look at how it failed.

Run i draws from its own seeded generator (campaign.draw_run), so with the same seed, ranges
and number of samples the replay draws what the campaign drew, flies it with the controller
the campaign's workers gave its kind of run (campaign_workers.WorkerSetup) and gives the same
result as the campaign's campaign.json, with the trajectory the campaign does not keep.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from attitude_nmpc.config import Config
from attitude_nmpc.simulation.campaign import (DEFAULT_STEPS, OVERLOAD_FACTOR, DrawRanges,
                                               draw_run, fly, run_result)
from attitude_nmpc.simulation.closed_loop import Trajectory


@dataclass(frozen=True)
class Replayed:
    result: dict  # the run's entry of campaign.json's runs_detail
    trajectory: Trajectory  # the closed loop, up to where it stopped


def replay_run(config: Config, index: int, seed: int = 0, steps: int = DEFAULT_STEPS,
               precision: str = "double", build_root=None, delay_compensation: bool = False,
               ranges: DrawRanges = DrawRanges(), controller: str = "c-rti",
               motors=None) -> Replayed:
    """Run `index` of the campaign of these arguments (those of campaign.run_campaign)."""
    from attitude_nmpc.simulation.campaign_workers import WorkerSetup  # cffi and the build
    if index < 0 or steps < 1:
        raise ValueError(f"the run index must be >= 0 and steps >= 1, got {index} and {steps}")
    setup = WorkerSetup(config, precision, build_root, steps, delay_compensation, controller,
                        motors)
    draw = setup.flown(draw_run(config, seed, index, steps, ranges))
    trajectory, failure = fly(config, setup.make_controller(draw.plant.input_delay), draw,
                              steps, motors)
    return Replayed(run_result(config, draw, trajectory, failure), trajectory)


def _deg(values) -> str:
    return " / ".join(f"{math.degrees(v):.2f}" for v in values)


def run_lines(result: dict, configured_lag: float | None = None) -> list[str]:
    """What the run drew and its verdict, for the terminal."""
    p = result["parameters"]
    lag = p["actuator_lag"]
    ratio = "" if configured_lag is None else f" ({lag / configured_lag:.2f}x the modeled)"
    setpoints = p["setpoints"]
    lines = [
        f"campaign run {result['index']}"
        + (f" (an overload run: the disturbance at {OVERLOAD_FACTOR:g}x its bound)"
           if result["overload"] else "") + ":",
        f"  actuator lag {1e3 * lag:.1f} ms{ratio}, input delay "
        f"{'yes' if p['input_delay'] else 'no'}, inertia x "
        + " / ".join(f"{f:.3f}" for f in p["inertia_mismatch"])
        + f", gyro noise {p['gyro_noise']:.2e} rad/s, angle noise {p['angle_noise']:.2e} rad",
        "  disturbance " + " / ".join(f"{d:.2e}" for d in p["disturbance"]) + " N m; "
        f"{len(setpoints)} set points (t s: roll / pitch / yaw deg): "
        + ", ".join(f"{t:g}: {_deg(eta_d)}" for t, *eta_d in setpoints),
        f"  steps completed {result['steps_completed']}"
        + ("" if result["failure"] is None else f" (stopped: {result['failure']})"),
    ]
    verdict = ("FAILED (" + ", ".join(result["failure_reasons"]) + ")" if result["failed"]
               else "passed")
    offsets = result["steady_state_offset_deg"]
    worst = result["worst_constraint"]
    lines.append(f"  verdict: {verdict}; diverged {'yes' if result['diverged'] else 'no'}; "
                 "steady-state offset roll / pitch / yaw "
                 + ("-" if offsets is None else " / ".join(f"{v:.3f}" for v in offsets)
                    + " deg")
                 + "; worst constraint ratio "
                 + ("-" if worst is None else f"{worst['ratio']:.4f} ({worst['bound']})"))
    return lines
