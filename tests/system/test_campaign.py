"""The robustness campaign (campaign.py, campaign_report.py, `attitude-nmpc campaign`):
its draws, its divergence test, consistent totals, and reproducibility: the same seed gives
the same report with 1 and 2 workers, and run i alone gives what the campaign gave."""
import json
import math

import numpy as np
import pytest

from attitude_nmpc.simulation import campaign
from attitude_nmpc import cli
from attitude_nmpc.simulation.campaign_report import (FIGURE_FILE, REPORT_FILE, summary_table,
                                                      write_figure)
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.simulation.metrics import BOUNDED

from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

RUNS, STEPS = 6, 200


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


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
        assert d.times[0] == 0 and np.all((holds >= 10) & (holds <= 100))
        assert d.times[-1] < 1500 * dt <= d.times[-1] + 100 * dt  # covers the run
    assert delays == {True, False}
    # Independent children: the 40 runs drew 40 different vehicles and noise seeds.
    assert len({d.plant.inertia_mismatch for d in draws}) == 40
    assert len({d.plant.seed for d in draws}) == 40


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
    code = cli.main(["campaign", str(PAPER_TOML), "--runs", "2", "--steps", "60",
                     "--workers", "1", "--seed", "3", "--out", str(out)])
    printed = capsys.readouterr().out
    report = json.loads((out / REPORT_FILE).read_text())
    assert code == (1 if report["aggregate"]["runs_diverged"] else 0)
    assert report["runs"] == 2 and report["steps"] == 60 and report["seed"] == 3
    assert (out / FIGURE_FILE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary_table(report) in printed
    assert "runs diverged" in printed and "status distribution over 120 steps" in printed


def test_the_figure_is_written_for_a_campaign_with_diverged_runs(config, tmp_path):
    draw = campaign.draw_run(config, 0, 0, 100)
    result = campaign.run_one(config, FullTorque(config), draw, 100)
    report = {"config": config.name, "runs": 1, "steps": 100, "seed": 0,
              "runs_detail": [result], "aggregate": campaign.aggregate([result])}
    assert write_figure(report, tmp_path).stat().st_size > 10_000


def test_known_delay_is_compensated(config, build_root):
    """--delay-compensation: the runs that draw the delay get a controller with
    input_delay_steps = 1. Seed 0's first runs include delayed ones that the plain
    controller loses (the 200-run campaign: 96 of 107 delayed runs diverge) and none of
    them diverges compensated."""
    draws = [campaign.draw_run(config, 0, i, 400) for i in range(6)]
    assert any(d.plant.input_delay for d in draws)
    plain = campaign.run_campaign(config, 6, seed=0, steps=400, workers=1,
                                  build_root=build_root, progress=False)
    known = campaign.run_campaign(config, 6, seed=0, steps=400, workers=2,
                                  build_root=build_root, progress=False,
                                  delay_compensation=True)
    assert known["delay_compensation"] is True and plain["delay_compensation"] is False
    delayed = [d.index for d in draws if d.plant.input_delay]
    assert any(plain["runs_detail"][i]["diverged"] for i in delayed)
    assert not any(known["runs_detail"][i]["diverged"] for i in delayed)
    # The runs without delay use the same controller either way.
    for d in draws:
        if not d.plant.input_delay:
            assert known["runs_detail"][d.index] == plain["runs_detail"][d.index]
