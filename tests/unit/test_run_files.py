"""The files of a run, a contract (issue 3): trajectory.csv and metrics.json."""
import json

import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.simulation.metrics import (MetricsFormatError, compute_metrics, read_metrics,
                                              summary, timing_table, write_metrics)
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import steps
from attitude_nmpc.simulation.trajectory_io import (TrajectoryFormatError, read_trajectory,
                                                    write_trajectory)

from helpers.paths import PAPER_TOML

CONFIG = load_config(PAPER_TOML)
HEADER = ("t,phi,theta,psi,dphi,dtheta,dpsi,u_phi,u_theta,u_psi,phi_d,theta_d,psi_d,eps,"
          "status,solve_us")
METRIC_KEYS = {"steps", "rms_angle_error_deg", "max_abs_angle_deg", "max_abs_rate",
               "max_torque_ratio", "constraint_violations", "status_counts", "certified_steps",
               "solves_per_step", "solve_us", "controller", "config"}


@pytest.fixture(scope="module")
def run():
    tr = run_closed_loop(CONFIG, make_controller("ctc", CONFIG), steps(CONFIG), 120,
                         PlantOptions(gyro_noise=1e-3, seed=1), progress=False)
    return tr, compute_metrics(tr, CONFIG)


def test_trajectory_csv_header_and_exact_round_trip(run, tmp_path):
    tr, _ = run
    path = write_trajectory(tr, tmp_path)
    assert path.name == "trajectory.csv"
    lines = path.read_text().splitlines()
    assert lines[0] == HEADER
    assert len(lines) == 1 + tr.steps
    assert lines[1].split(",")[14] == str(statuses.FALLBACK_LAW)  # status as an integer
    back = read_trajectory(tmp_path)
    for name, values in (("t", tr.t), ("eps", tr.eps), ("solve_us", tr.solve_us)):
        np.testing.assert_array_equal(back[name], values)  # repr round-trips exactly
    np.testing.assert_array_equal(np.c_[back["phi"], back["theta"], back["psi"]], tr.eta)
    np.testing.assert_array_equal(np.c_[back["dphi"], back["dtheta"], back["dpsi"]], tr.eta_dot)
    np.testing.assert_array_equal(np.c_[back["u_phi"], back["u_theta"], back["u_psi"]], tr.u)
    np.testing.assert_array_equal(np.c_[back["phi_d"], back["theta_d"], back["psi_d"]], tr.eta_d)
    np.testing.assert_array_equal(back["status"], tr.status)
    assert back["status"].dtype.kind == "i"


def test_metrics_json_keys_and_shapes(run, tmp_path):
    tr, metrics = run
    path = write_metrics(metrics, tmp_path)
    data = json.loads(path.read_text())
    assert METRIC_KEYS <= set(data)
    assert data["steps"] == 120
    assert len(data["rms_angle_error_deg"]) == 3 and len(data["max_torque_ratio"]) == 3
    assert len(data["max_abs_angle_deg"]) == 2 and len(data["max_abs_rate"]) == 2
    assert set(data["constraint_violations"]) == {"phi", "theta", "omega_x", "omega_y",
                                                  "u_phi", "u_theta", "u_psi"}
    assert set(data["max_constraint_ratio"]) == set(data["constraint_violations"])
    assert set(data["solve_us"]) == {"mean", "median", "min", "max", "std"}
    assert set(data["solves_per_step"]) == {"mean", "max"}
    assert set(data["status_counts"]) == {"0", "1", "2", "3"}
    assert sum(s["count"] for s in data["status_counts"].values()) == 120
    assert data["plant"]["gyro_noise"] == 1e-3
    assert read_metrics(tmp_path) == data


def test_metrics_agree_with_the_csv(run, tmp_path):
    """What metrics.json says can be recomputed from trajectory.csv."""
    tr, metrics = run
    write_trajectory(tr, tmp_path)
    t = read_trajectory(tmp_path)
    err = np.c_[t["phi"] - t["phi_d"], t["theta"] - t["theta_d"], t["psi"] - t["psi_d"]]
    np.testing.assert_allclose(metrics["rms_angle_error_deg"],
                               np.degrees(np.sqrt(np.mean(err**2, axis=0))), rtol=1e-14)
    np.testing.assert_allclose(metrics["solve_us"]["median"], np.median(t["solve_us"]),
                               rtol=1e-15)
    assert metrics["status_counts"]["2"]["count"] == int(np.sum(t["status"] == 2))


def test_summary_and_timing_table(run):
    _, metrics = run
    text = summary(metrics)
    assert "ctc on steps (paper_quad), 120 steps" in text
    assert "constraint violations: none" in text
    table = timing_table(metrics)
    assert "paper (Python + IPOPT)     54.000   30.900   93.700   10.000" in table
    mean_ms = f"{metrics['solve_us']['mean'] / 1000:9.3f}"
    assert table.splitlines()[2].startswith("this run".ljust(24) + mean_ms)


@pytest.mark.parametrize("text, message", [
    ("", ":1: expected the header"),
    ("t,phi\n1,2\n", ":1: expected the header"),
    (HEADER + "\n1,2\n", ":2: expected 16 values, got 2"),
    (HEADER + "\n" + ",".join(["0"] * 15) + ",x\n", ":2: a value is not a number"),
    (HEADER + "\n" + ",".join(["0"] * 15) + ",nan\n", ":2: a value is not finite"),
])
def test_malformed_trajectory_csv(tmp_path, text, message):
    (tmp_path / "trajectory.csv").write_text(text)
    with pytest.raises(TrajectoryFormatError, match=message):
        read_trajectory(tmp_path)


def test_header_only_and_missing_trajectory(tmp_path):
    (tmp_path / "trajectory.csv").write_text(HEADER + "\n")
    with pytest.raises(TrajectoryFormatError, match="no steps"):
        read_trajectory(tmp_path)
    with pytest.raises(TrajectoryFormatError, match="cannot read"):
        read_trajectory(tmp_path / "elsewhere.csv")


def test_malformed_metrics_json(tmp_path):
    path = tmp_path / "metrics.json"
    path.write_text("{not json")
    with pytest.raises(MetricsFormatError, match="not valid JSON"):
        read_metrics(tmp_path)
    path.write_text("[1, 2]")
    with pytest.raises(MetricsFormatError, match="a JSON object"):
        read_metrics(tmp_path)
    path.write_text('{"steps": 3}')
    with pytest.raises(MetricsFormatError, match="missing key.*rms_angle_error_deg"):
        read_metrics(tmp_path)
