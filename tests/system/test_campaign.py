"""The robustness campaign (campaign.py, campaign_workers.py, campaign_report.py,
`attitude-nmpc campaign`): its draws, its divergence test, its offsets and lag margin,
consistent totals, the overload runs apart, and reproducibility: the same seed gives the same
report with 1 and 2 workers and on a Dask cluster, and run i alone gives what the campaign
gave."""
import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from attitude_nmpc.simulation import campaign
from attitude_nmpc import api, cli
from attitude_nmpc.simulation.campaign_report import (FIGURE_FILE, REPORT_FILE, summary_table,
                                                      write_figure, write_report)
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.simulation.campaign_workers import SchedulerError, connect
from attitude_nmpc.simulation.metrics import BOUNDED

from helpers.paths import EXAMPLES, PAPER_TOML

DISTURBANCE_TOML = EXAMPLES / "paper_disturbance.toml"

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

RUNS, STEPS = 6, 200


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module")
def disturbed():
    return load_config(DISTURBANCE_TOML)


@pytest.fixture(scope="module")
def build_root(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


@pytest.fixture(scope="module")
def two_workers(config, build_root):
    return campaign.run_campaign(config, RUNS, seed=7, steps=STEPS, workers=2,
                                 build_root=build_root, progress=False)


@pytest.fixture(scope="module")
def one_worker(config, build_root):
    return campaign.run_campaign(config, RUNS, seed=7, steps=STEPS, workers=1,
                                 build_root=build_root, progress=False)


def test_draws_stay_in_their_ranges(config):
    dt = config.controller.sample_time
    tilt = campaign.TILT_FRACTION * config.constraints.angle_max
    draws = [campaign.draw_run(config, 3, i, 1500) for i in range(40)]
    delays = set()
    for d in draws:
        assert all(0.7 <= f <= 1.3 for f in d.plant.inertia_mismatch)
        assert 0 <= d.plant.gyro_noise <= 0.01 and 0 <= d.plant.angle_noise <= 1e-3
        delays.add(d.plant.input_delay)
        setpoints = np.array(d.setpoints)
        assert np.all(np.abs(setpoints[:, :2]) <= tilt)
        assert np.all(np.abs(setpoints[:, 2]) <= campaign.YAW_RANGE)
        holds = np.diff(np.round(np.array(d.times) / dt))
        assert d.times[0] == 0 and np.all((holds >= 100) & (holds <= 300))
        assert d.times[-1] < 1500 * dt <= d.times[-1] + 300 * dt  # covers the run
        assert 0 <= d.plant.actuator_lag <= 0.03
        # Without a [disturbance] table: no disturbance, no overload run.
        assert d.plant.disturbance == (0.0, 0.0, 0.0) and not d.overload
    assert delays == {True, False}
    assert max(d.plant.actuator_lag for d in draws) > 0.025
    # Independent children: the 40 runs drew 40 different vehicles and noise seeds.
    assert len({d.plant.inertia_mismatch for d in draws}) == 40
    assert len({d.plant.seed for d in draws}) == 40


def test_disturbance_draws_within_the_bound_and_at_one_and_a_half_times_it(disturbed):
    bound = np.array(disturbed.disturbance.torque_max)
    ranges = campaign.DrawRanges(lag_range=(0.005, 0.01), overload_share=0.25)
    draws = [campaign.draw_run(disturbed, 3, i, 300, ranges) for i in range(200)]
    overload = [d for d in draws if d.overload]
    within = [d for d in draws if not d.overload]
    assert 30 <= len(overload) <= 70  # binomial(200, 0.25): mean 50, std 6.1
    for d in overload:
        np.testing.assert_allclose(np.abs(d.plant.disturbance), 1.5 * bound, rtol=1e-15)
    d_within = np.array([d.plant.disturbance for d in within])
    assert np.all(np.abs(d_within) <= bound)
    # Uniform in [-bound, bound]: both signs, and near the bound on each axis.
    assert np.all(d_within.max(axis=0) > 0.9 * bound) and np.all(d_within.min(axis=0) < -0.9 * bound)
    assert all(0.005 <= d.plant.actuator_lag <= 0.01 for d in draws)
    # The overload share changes which runs are overloaded, not the rest of the draws.
    plain = campaign.draw_run(disturbed, 3, 0, 300)
    assert plain.plant.inertia_mismatch == draws[0].plant.inertia_mismatch
    assert plain.setpoints == draws[0].setpoints


@pytest.mark.parametrize("ranges", [dict(lag_range=(0.02, 0.01)), dict(lag_range=(-0.01, 0.0)),
                                    dict(overload_share=1.5)])
def test_bad_draw_ranges_are_refused(ranges):
    with pytest.raises(ValueError):
        campaign.DrawRanges(**ranges)


def test_steady_state_offset_is_the_mean_error_over_the_last_half_second_of_each_hold():
    """Holds of 150, 40 and 120 samples (both shorter than OFFSET_MIN_HOLD = 1.5 s: no steady
    state, not counted) and 160 samples (the run stops there); the error is +0.2 deg over the
    first 100 samples of the first hold, then a constant offset per hold, with +-0.05 deg of
    alternating noise that averages out over 50 samples."""
    dt, steps = 0.01, 470
    eta_d = np.zeros((steps, 3))
    error = np.zeros((steps, 3))
    error[:100] = 0.2
    error[100:150] = [0.01, -0.02, 0.0]
    error[150:190] = 5.0  # a hold of 0.4 s
    error[190:310] = 1.0  # a hold of 1.2 s: its last 0.5 s are not counted either
    error[310:] = [0.0, 0.03, -0.04]
    error += 0.05 * (-1.0) ** np.arange(steps)[:, None]
    trajectory = SimpleNamespace(eta=np.radians(error), eta_d=eta_d, steps=steps)
    offsets = campaign.steady_state_offsets(trajectory, (0.0, 1.5, 1.9, 3.1), dt)
    np.testing.assert_allclose(offsets, [[0.01, 0.02, 0.0], [0.0, 0.03, 0.04]], atol=1e-12)


def lag_result(index, lag, diverged):
    return {"index": index, "diverged": diverged, "parameters": {"actuator_lag": lag}}


def test_lag_margin_is_the_largest_lag_below_the_first_divergence():
    runs = [lag_result(0, 0.004, False), lag_result(1, 0.012, True), lag_result(2, 0.009, False),
            lag_result(3, 0.02, False), lag_result(4, 0.015, True)]
    assert campaign.lag_margin(runs) == {"largest_without_divergence_s": 0.009,
                                         "smallest_diverged_s": 0.012}
    calm = [r for r in runs if not r["diverged"]]
    assert campaign.lag_margin(calm) == {"largest_without_divergence_s": 0.02,
                                         "smallest_diverged_s": None}


def test_the_lag_margin_as_a_ratio_of_the_modeled_lag():
    runs = [lag_result(0, 0.036, False), lag_result(1, 0.1, True), lag_result(2, 0.09, False)]
    margin = campaign.lag_margin(runs, configured=0.072)
    assert margin["largest_without_divergence_s"] == 0.09
    assert margin["largest_ratio_without_divergence"] == pytest.approx(1.25, rel=1e-15)
    assert margin["smallest_diverged_ratio"] == pytest.approx(0.1 / 0.072, rel=1e-15)


def test_with_the_lag_modeled_the_true_lag_is_drawn_as_a_ratio_of_it(tmp_path, capsys):
    """crazyflie.toml (72 ms modeled): by default 0.5-2x, i.e. 36-144 ms, and the summary
    prints the lag margin; --lag-ratio changes the range, and refuses what does not fit."""
    lag_toml = EXAMPLES / "crazyflie.toml"
    out = tmp_path / "campaign"
    code = cli.main(["campaign", str(lag_toml), "--runs", "2", "--samples", "40",
                     "--workers", "1", "--out", str(out), "--lag-ratio", "0.9", "1.1"])
    printed = capsys.readouterr().out
    report = json.loads((out / REPORT_FILE).read_text())
    assert code in (0, 1)
    assert report["draws"]["configured_lag_s"] == pytest.approx(0.072, rel=1e-15)
    assert report["draws"]["actuator_lag_s"] == pytest.approx([0.9 * 0.072, 1.1 * 0.072],
                                                               rel=1e-15)
    lags = [r["parameters"]["actuator_lag"] for r in report["runs_detail"]]
    assert all(0.9 * 0.072 <= lag <= 1.1 * 0.072 for lag in lags)
    margin = report["aggregate"]["actuator_lag"]
    if margin["smallest_diverged_s"] is None:
        assert margin["largest_ratio_without_divergence"] == pytest.approx(max(lags) / 0.072)
    assert "lag margin (largest true / modeled time constant" in printed
    assert "(0.9..1.1 x the modeled 72 ms)" in printed
    args = cli.build_parser().parse_args(["campaign", str(lag_toml), "--runs", "1"])
    config = load_config(lag_toml)
    from attitude_nmpc.commands.campaign import lag_draw
    assert lag_draw(args, config, None) == (pytest.approx((0.036, 0.144), rel=1e-15), 0.072)
    # Refused: a ratio without a modeled lag, both ranges, MIN > MAX.
    for argv in ([str(PAPER_TOML), "--lag-ratio", "0.5", "2"],
                 [str(lag_toml), "--lag-ratio", "0.5", "2", "--actuator-lag-ms", "0,30"],
                 [str(lag_toml), "--lag-ratio", "2", "0.5"]):
        assert cli.main(["campaign", *argv, "--runs", "1", "--out", str(tmp_path / "x")]) == 2
        assert "--lag-ratio" in capsys.readouterr().err


def test_an_unmodelled_actuator_lag_of_30_ms_destabilizes_the_paper_tuning(config, build_root):
    """Run 2 of seed 0 (J_y 25 % light) without lag, with a 15 ms and with a 30 ms lag: the
    controller holds the vehicle at 15 ms, with the rate bound exceeded by 15 %, and loses it
    at 30 ms. Without a work budget it diverged there (|phi| beyond 45 deg); with
    paper.toml's (docs/method.md §8.11) the steps that run out of work fall to the fallback
    law, which keeps the vehicle within 45 deg, but it leaves the rate bound 2.9 times and
    loses the set point (measured 3.6 deg off; the loop is chaotic there, so its offset moves
    with any change of the solver's path: 7.4 deg before an INFEASIBLE search stopped being
    continued)."""
    controller = CRtiController(config, build_root=build_root)
    draw = campaign.draw_run(config, 0, 2, 600)
    results = {}
    for lag in (0.0, 0.015, 0.03):
        plant = dataclasses.replace(draw.plant, actuator_lag=lag, input_delay=False)
        results[lag] = campaign.run_one(config, controller,
                                        dataclasses.replace(draw, plant=plant), 600)
    assert not any(results[lag]["diverged"] for lag in results)
    assert results[0.0]["worst_constraint"]["ratio"] < 1.01
    assert 1.05 < results[0.015]["worst_constraint"]["ratio"] < 1.2
    assert results[0.03]["worst_constraint"]["ratio"] > 2.5
    assert results[0.03]["max_steady_state_offset_deg"] > 1.0  # lost: settled is 0.03 deg
    assert results[0.03]["status_counts"].get("3", 0) > 200  # of 600 steps: measured 322
    for lag in (0.0, 0.015):  # settled: hundredths of a degree
        assert results[lag]["max_steady_state_offset_deg"] < 0.02


def test_a_run_is_drawn_alone_as_in_its_campaign(config):
    assert campaign.draw_run(config, 5, 3, STEPS) == campaign.draw_run(config, 5, 3, STEPS)
    assert campaign.draw_run(config, 5, 3, STEPS) != campaign.draw_run(config, 5, 4, STEPS)
    assert campaign.draw_run(config, 5, 3, STEPS) != campaign.draw_run(config, 6, 3, STEPS)


def test_the_report_adds_up(two_workers, config):
    report, a = two_workers, two_workers["aggregate"]
    runs = report["runs_detail"]
    assert [r["index"] for r in runs] == list(range(RUNS))
    for r in runs:
        assert sum(r["status_counts"].values()) == r["steps_completed"]
        assert all(0 <= r["constraint_violations"][b] <= r["steps_completed"] for b in BOUNDED)
        # A violation is a ratio above 1 (+ tolerance): the counts and the maxima agree.
        for b in BOUNDED:
            assert (r["constraint_violations"][b] > 0) == (r["max_constraint_ratio"][b]
                                                           > 1 + 1e-6)
        assert r["rms_tilt_error_deg"] > 0 and math.isfinite(r["rms_tilt_error_deg"])
        phi, theta, _ = r["rms_angle_error_deg"]
        assert r["rms_tilt_error_deg"] == pytest.approx(math.sqrt((phi**2 + theta**2) / 2),
                                                        rel=1e-12)
        worst = max(BOUNDED, key=lambda b: r["max_constraint_ratio"][b])
        assert r["worst_constraint"] == {"bound": worst,
                                         "ratio": r["max_constraint_ratio"][worst]}
        assert r["status_shares"] == {c: n / r["steps_completed"]
                                      for c, n in r["status_counts"].items()}
        if r["steady_state_offset_deg"]:
            assert r["max_steady_state_offset_deg"] == max(r["steady_state_offset_deg"])
        else:  # no hold of OFFSET_MIN_HOLD within the completed steps: no steady state
            assert r["max_steady_state_offset_deg"] is None
            starts = [round(t / report["sample_time"]) for t, *_ in
                      r["parameters"]["setpoints"]]
            ends = [min(e, r["steps_completed"]) for e in starts[1:] + [r["steps_completed"]]]
            assert all(e - b < campaign.OFFSET_MIN_HOLD / report["sample_time"]
                       for b, e in zip(starts, ends))
        assert r["overload"] is False and r["parameters"]["disturbance"] == [0.0, 0.0, 0.0]
    completed = sum(r["steps_completed"] for r in runs)
    assert a["steps"] == completed
    assert sum(s["steps"] for s in a["status_distribution"].values()) == completed
    assert sum(s["fraction"] for s in a["status_distribution"].values()) == pytest.approx(1.0)
    for code, s in a["status_distribution"].items():
        assert s["steps"] == sum(r["status_counts"].get(code, 0) for r in runs)
        assert s["runs"] == sum(1 for r in runs if r["status_counts"].get(code, 0))
    for b in BOUNDED:
        v = a["constraint_violations"][b]
        assert v["steps"] == sum(r["constraint_violations"][b] for r in runs)
        assert v["runs"] == sum(1 for r in runs if r["constraint_violations"][b])
        assert v["max_ratio"] == max(r["max_constraint_ratio"][b] for r in runs)
    assert a["runs_diverged"] == len(a["diverged_runs"]) == sum(r["diverged"] for r in runs)
    assert a["runs"] == RUNS and report["aggregate_overload"] is None  # no [disturbance] table
    split = a["diverged_by_delay"]
    assert split["with_delay"]["runs"] + split["without_delay"]["runs"] == RUNS
    assert split["with_delay"]["diverged"] + split["without_delay"]["diverged"] == a["runs_diverged"]
    assert split["with_delay"]["runs"] == sum(r["parameters"]["input_delay"] for r in runs)
    # Every run in one band of the drawn lag (default 0-30 ms), every failed run counted once.
    bands = a["failed_by_lag"]
    assert len(bands) == campaign.LAG_BINS and bands[0]["lag_s"][0] == 0.0
    assert bands[-1]["lag_s"][1] == pytest.approx(campaign.LAG_RANGE[1], rel=1e-15)
    assert sum(b[k]["runs"] for b in bands for k in ("with_delay", "without_delay")) == RUNS
    assert sum(b[k]["failed"] for b in bands
               for k in ("with_delay", "without_delay")) == a["runs_failed"]
    # A run off its set point is off on at least one axis, and on at most all three.
    by_axis = a["offset_failed_by_axis"].values()
    assert max(by_axis) <= a["failed_by_reason"]["offset"] <= sum(by_axis)
    top = max(runs, key=lambda r: r["worst_constraint"]["ratio"])
    assert a["worst_constraint"] == {**top["worst_constraint"], "run": top["index"]}
    # a run that stopped before the end of its first hold has no offset: it counts as diverged
    offsets = [r["max_steady_state_offset_deg"] for r in runs
               if r["max_steady_state_offset_deg"] is not None]
    assert a["steady_state_offset_deg"]["p95"] == pytest.approx(np.percentile(offsets, 95),
                                                                rel=1e-12)
    assert a["actuator_lag"] == campaign.lag_margin(runs)
    rms = sorted(r["rms_tilt_error_deg"] for r in runs)
    p = a["rms_tilt_error_deg"]
    assert p["min"] == rms[0] and p["max"] == rms[-1]
    assert p["min"] <= p["p5"] <= p["p25"] <= p["p50"] <= p["p75"] <= p["p95"] <= p["max"]
    assert p["p50"] == pytest.approx(float(np.median(rms)), rel=1e-12)
    # No timing anywhere: nothing in the report may differ between identical campaigns.
    assert "solve_us" not in json.dumps(report) and "time_s" not in json.dumps(report)


def test_the_same_seed_gives_the_same_report_with_one_and_two_workers(one_worker, two_workers):
    assert json.dumps(one_worker, sort_keys=True) == json.dumps(two_workers, sort_keys=True)


def test_a_different_seed_draws_different_runs(config, build_root, two_workers):
    other = campaign.run_campaign(config, 2, seed=8, steps=50, workers=1,
                                  build_root=build_root, progress=False)
    for mine, theirs in zip(two_workers["runs_detail"], other["runs_detail"]):
        assert mine["parameters"]["inertia_mismatch"] != theirs["parameters"]["inertia_mismatch"]
        assert mine["parameters"]["setpoints"][0] != theirs["parameters"]["setpoints"][0]


def test_run_i_alone_gives_what_the_campaign_gave(config, build_root, two_workers):
    controller = CRtiController(config, build_root=build_root)
    alone = campaign.run_one(config, controller, campaign.draw_run(config, 7, 4, STEPS), STEPS)
    assert json.dumps(alone, sort_keys=True) == json.dumps(two_workers["runs_detail"][4],
                                                           sort_keys=True)


class FullTorque:
    """A controller that always commands the largest roll torque: the vehicle tumbles."""

    name = "full-torque"

    def __init__(self, config):
        self.u = np.array([config.constraints.torque_max[0], 0.0, 0.0])

    def reset(self):
        pass

    def step(self, x, eta_d):
        return StepResult(u=self.u.copy(), status=2, eps=0.0, solve_us=0.0)


def test_a_tumbling_vehicle_counts_as_diverged(config):
    draw = campaign.draw_run(config, 0, 0, 300)
    result = campaign.run_one(config, FullTorque(config), draw, 300)
    assert result["diverged"]
    assert max(result["max_abs_tilt_deg"]) > 45.0  # u_max / J_x = 307 rad/s^2: 45 deg in 0.07 s
    assert result["constraint_violations"]["phi"] > 0
    assert result["status_counts"] == {"2": result["steps_completed"]}


def test_the_cli_writes_the_report_the_figure_and_a_table(tmp_path, capsys):
    out = tmp_path / "campaign"
    code = cli.main(["campaign", str(PAPER_TOML), "--runs", "2", "--samples", "60",
                     "--workers", "1", "--seed", "3", "--out", str(out)])
    printed = capsys.readouterr().out
    report = json.loads((out / REPORT_FILE).read_text())
    assert code == (1 if report["aggregate"]["runs_failed"] else 0)
    assert report["runs"] == 2 and report["steps"] == 60 and report["seed"] == 3
    assert (out / FIGURE_FILE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary_table(report) in printed
    assert "runs diverged" in printed and "status distribution over 120 steps" in printed
    # The verdict comes first.
    group = printed.split("runs with the disturbance within its bound:\n", 1)[1]
    assert group.startswith(f"  RUNS FAILED: {report['aggregate']['runs_failed']} / 2")


def _result(diverged=False, ratio=1.0, offset=0.01):
    return {"diverged": diverged, "worst_constraint": {"bound": "phi", "ratio": ratio},
            "max_steady_state_offset_deg": offset}


@pytest.mark.parametrize("result, reasons", [
    (_result(), []),
    (_result(ratio=1.5), []),  # at the factor: still within
    (_result(ratio=1.5000001), ["limit"]),
    (_result(offset=1.0), []),
    (_result(offset=1.0001), ["offset"]),
    (_result(diverged=True, ratio=5.0, offset=30.0), ["diverged", "limit", "offset"]),
    ({"diverged": True, "worst_constraint": None, "max_steady_state_offset_deg": None},
     ["diverged"]),  # stopped before its first step
    ({**_result(), "max_steady_state_offset_deg": None}, []),  # no hold long enough
])
def test_a_run_fails_beyond_a_limit_off_its_set_point_or_diverged(result, reasons):
    assert campaign.failure_reasons(result) == reasons
    assert campaign.with_verdict(result)["failed"] == bool(reasons)


def test_a_lost_vehicle_within_45_deg_fails_the_campaign(config, build_root):
    """paper.toml under up to 30 ms of unmodelled lag: no run goes beyond 45 deg, but
    the runs that leave their limits several times over, or spin in yaw, are failed runs
    (measured on seed 0's 8 runs: 7 failed, 0 diverged; 7 beyond 1.5x a limit, 5 more than
    1 deg off)."""
    report = campaign.run_campaign(config, 8, seed=0, workers=2, build_root=build_root,
                                   progress=False)
    a = report["aggregate"]
    assert a["runs_diverged"] == 0
    assert a["runs_failed"] >= 4
    for r in report["runs_detail"]:
        assert r["failed"] == (r["worst_constraint"]["ratio"] > 1.5
                               or r["max_steady_state_offset_deg"] > 1.0)
    assert a["failed_runs"] == [r["index"] for r in report["runs_detail"] if r["failed"]]
    assert a["failed_by_reason"]["limit"] == sum(
        1 for r in report["runs_detail"] if r["worst_constraint"]["ratio"] > 1.5)


def test_the_figure_is_written_for_a_campaign_with_diverged_runs(config, tmp_path):
    draw = campaign.draw_run(config, 0, 0, 100)
    result = campaign.run_one(config, FullTorque(config), draw, 100)
    report = {"config": config.name, "runs": 1, "steps": 100, "seed": 0,
              "draws": {"overload_factor": 1.5}, "aggregate_overload": None,
              "runs_detail": [result], "aggregate": campaign.aggregate([result])}
    assert write_figure(report, tmp_path).stat().st_size > 10_000


NO_LAG = campaign.DrawRanges(lag_range=(0.0, 0.0))


@pytest.fixture(scope="module")
def compensated(config, build_root):
    """Seed 0's first 6 runs, 400 steps, no actuator lag, the delay compensated."""
    return campaign.run_campaign(config, 6, seed=0, steps=400, workers=2,
                                 build_root=build_root, progress=False,
                                 delay_compensation=True, ranges=NO_LAG)


def test_known_delay_is_compensated(config, build_root, compensated):
    """--delay-compensation: the runs that draw the delay get a controller with
    input_delay_steps = 1. Without actuator lag, seed 0's first runs include delayed ones in
    which the plain controller leaves the limits far behind (worst ratios 3.0 and 3.8; since
    the ladder keeps the shifted plan only within the limits they no longer diverge) and
    which the compensated one flies certified within the limits."""
    draws = [campaign.draw_run(config, 0, i, 400, NO_LAG) for i in range(6)]
    assert any(d.plant.input_delay for d in draws)
    plain = campaign.run_campaign(config, 6, seed=0, steps=400, workers=1,
                                  build_root=build_root, progress=False, ranges=NO_LAG)
    known = compensated
    assert known["delay_compensation"] is True and plain["delay_compensation"] is False
    delayed = [d.index for d in draws if d.plant.input_delay]
    assert any(plain["runs_detail"][i]["worst_constraint"]["ratio"] > 2.0 for i in delayed)
    for i in delayed:
        run = known["runs_detail"][i]
        assert not run["diverged"] and run["worst_constraint"]["ratio"] <= 1.0 + 1e-6
        assert run["status_shares"]["0"] > 0.8
    # The runs without delay use the same controller either way.
    for d in draws:
        if not d.plant.input_delay:
            assert known["runs_detail"][d.index] == plain["runs_detail"][d.index]


def test_a_replayed_run_is_the_campaigns_with_its_trajectory(config, build_root, compensated):
    """replay_run flies run i alone with the controller of its kind (here a delayed and an
    undelayed run of a compensated campaign) and gives the campaign's result for it, from
    its own closed loop: the trajectory's steps and worst tilt are the result's."""
    delayed = [r["index"] for r in compensated["runs_detail"] if r["parameters"]["input_delay"]]
    plain = [r["index"] for r in compensated["runs_detail"]
             if not r["parameters"]["input_delay"]]
    for index in (delayed[0], plain[0]):
        replayed = api.replay_campaign_run(config, index, seed=0, steps=400,
                                           build_root=build_root, delay_compensation=True,
                                           ranges=NO_LAG)
        assert json.dumps(replayed.result, sort_keys=True) == json.dumps(
            compensated["runs_detail"][index], sort_keys=True)
        assert replayed.trajectory.steps == replayed.result["steps_completed"] == 400
        tilt = np.degrees(np.max(np.abs(replayed.trajectory.eta[:, :2]), axis=0))
        np.testing.assert_allclose(tilt, replayed.result["max_abs_tilt_deg"], rtol=1e-12)


def test_the_cli_replays_a_run_and_writes_its_trajectory(tmp_path, capsys):
    """campaign --replay-run I with the options of a campaign: run I's entry of its
    campaign.json, its trajectory and metrics, and the campaign's exit status for it."""
    options = [str(PAPER_TOML), "--samples", "60", "--seed", "3"]
    cli.main(["campaign", *options, "--runs", "2", "--workers", "1",
              "--out", str(tmp_path / "all")])
    report = json.loads((tmp_path / "all" / REPORT_FILE).read_text())
    capsys.readouterr()
    out = tmp_path / "one"
    code = cli.main(["campaign", *options, "--replay-run", "1", "--out", str(out)])
    printed = capsys.readouterr().out
    run = json.loads((out / "run.json").read_text())
    assert run == report["runs_detail"][1]
    assert code == (1 if run["failed"] else 0)
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + 60
    assert json.loads((out / "metrics.json").read_text())["steps"] == 60
    assert printed.startswith("campaign run 1:\n")
    assert ("verdict: " + ("FAILED" if run["failed"] else "passed")) in printed


@pytest.mark.parametrize("options, message", [
    ([], "--runs N (or --replay-run I)"),
    (["--runs", "2", "--replay-run", "2"], "--replay-run 2 is not among the 2 runs (0..1)"),
    (["--replay-run", "0", "--workers", "2"], "--workers and --scheduler do not apply"),
    (["--runs", "2", "--plot"], "--plot draws one run's figures: it needs --replay-run I"),
])
def test_bad_replay_options_are_refused(options, message, tmp_path, capsys):
    assert cli.main(["campaign", str(PAPER_TOML), "--out", str(tmp_path), *options]) == 2
    assert message in capsys.readouterr().err


@pytest.fixture(scope="module")
def overloaded(disturbed, build_root):
    """Runs with the [disturbance] table, half of them at 1.5x its bound."""
    ranges = campaign.DrawRanges(overload_share=0.5)
    return campaign.run_campaign(disturbed, 6, seed=2, steps=150, workers=2,
                                 build_root=build_root, progress=False, ranges=ranges)


def test_the_overload_runs_are_reported_apart(overloaded, disturbed):
    report = overloaded
    runs = report["runs_detail"]
    over = [r for r in runs if r["overload"]]
    within = [r for r in runs if not r["overload"]]
    assert over and within  # seed 2: both kinds among the 6 runs
    bound = np.array(disturbed.disturbance.torque_max)
    for r in over:
        np.testing.assert_allclose(np.abs(r["parameters"]["disturbance"]), 1.5 * bound)
    for r in within:
        assert np.all(np.abs(r["parameters"]["disturbance"]) <= bound)
    lag_range = tuple(report["draws"]["actuator_lag_s"])
    assert report["aggregate"] == campaign.aggregate(within, lag_range=lag_range)
    assert report["aggregate_overload"] == campaign.aggregate(over, lag_range=lag_range)
    assert report["aggregate"]["runs"] + report["aggregate_overload"]["runs"] == 6
    assert report["draws"]["disturbance_max"] == list(bound)
    assert report["draws"]["overload_share"] == 0.5
    table = summary_table(report)
    assert "overload runs, the disturbance at 1.5x its bound" in table
    assert "largest actuator lag with no divergence" in table


def test_the_figure_shows_the_overload_runs(overloaded, tmp_path):
    assert write_figure(overloaded, tmp_path).stat().st_size > 10_000


@pytest.fixture(scope="module")
def dask_cluster():
    from dask.distributed import LocalCluster  # a dependency of the package
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        yield cluster


def test_a_dask_cluster_writes_the_same_campaign_json_as_the_local_pool(
        overloaded, disturbed, build_root, dask_cluster, tmp_path):
    ranges = campaign.DrawRanges(overload_share=0.5)
    on_dask = campaign.run_campaign(disturbed, 6, seed=2, steps=150, build_root=build_root,
                                    progress=False, ranges=ranges,
                                    scheduler=dask_cluster.scheduler_address)
    local, remote = tmp_path / "local", tmp_path / "dask"
    local.mkdir()
    remote.mkdir()
    assert (write_report(on_dask, remote).read_bytes()
            == write_report(overloaded, local).read_bytes())


def test_the_cli_runs_on_a_dask_scheduler(dask_cluster, tmp_path, capsys):
    out = tmp_path / "campaign"
    code = cli.main(["campaign", str(PAPER_TOML), "--runs", "2", "--samples", "60", "--seed", "3",
                     "--scheduler", dask_cluster.scheduler_address, "--out", str(out)])
    printed = capsys.readouterr().out
    report = json.loads((out / REPORT_FILE).read_text())
    assert code == (1 if report["aggregate"]["runs_failed"] else 0)
    assert report["aggregate"]["runs_diverged"] == 0 and report["runs"] == 2
    assert f"on the Dask cluster at {dask_cluster.scheduler_address}" in printed


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(SchedulerError, match="cannot reach the Dask scheduler at "
                                             "'tcp://127.0.0.1:9' within 0.5 s"):
        connect("tcp://127.0.0.1:9", timeout=0.5)
    code = cli.main(["campaign", str(PAPER_TOML), "--runs", "2", "--scheduler", "host:::",
                     "--out", str(tmp_path / "c")])
    assert code == 2
    assert "error: bad Dask scheduler address 'host:::'" in capsys.readouterr().err


@pytest.mark.parametrize("option", [["--actuator-lag-ms", "30,5"], ["--actuator-lag-ms", "5"],
                                    ["--actuator-lag-ms", "-1,5"], ["--overload-share", "1.2"]])
def test_bad_draw_options_are_refused(option, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["campaign", str(PAPER_TOML), "--runs", "1", "--out", str(tmp_path), *option])
    assert exit_info.value.code == 2
    assert option[0] in capsys.readouterr().err
