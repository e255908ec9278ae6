"""Issue 3's acceptance on the whole `paper` scenario: python-ipopt (the paper's method) and
python-rti (the algorithm of the C controller) side by side, with their figures."""
import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.simulation.metrics import compute_metrics
from attitude_nmpc.simulation.plots import write_figures
from attitude_nmpc.simulation.scenarios import paper

from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

CONFIG = load_config(PAPER_TOML)


@pytest.fixture(scope="module")
def runs():
    scenario = paper(CONFIG)
    out = {}
    for name in ("python-ipopt", "python-rti"):
        tr = run_closed_loop(CONFIG, make_controller(name, CONFIG), scenario, progress=False)
        out[name] = (tr, compute_metrics(tr, CONFIG))
    return out


def test_python_ipopt_tracks_closely_within_the_bounds(runs):
    tr, metrics = runs["python-ipopt"]
    assert tr.steps == 1500
    # metrics count a violation beyond 1e-6 relative: Ipopt's tolerance (docs/method.md §6).
    assert all(count == 0 for count in metrics["constraint_violations"].values())
    # Close tracking: the error is a small fraction of the +-4 deg reference (measured
    # 0.63 / 0.59 / 2.16 deg RMS, the yaw reference spanning +-30 deg).
    rms = metrics["rms_angle_error_deg"]
    assert rms[0] < 1.0 and rms[1] < 1.0 and rms[2] < 3.0


def test_python_rti_within_ten_percent_of_python_ipopt(runs):
    rms_ipopt = np.array(runs["python-ipopt"][1]["rms_angle_error_deg"])
    rms_rti = np.array(runs["python-rti"][1]["rms_angle_error_deg"])
    assert np.all(np.abs(rms_rti - rms_ipopt) <= 0.10 * rms_ipopt)
    rti = runs["python-rti"][1]
    assert rti["certified_steps"] >= 0.98 * rti["steps"]
    assert rti["solves_per_step"]["mean"] <= 1.3
    # Every applied plan passed the check, or its step is counted as a fallback.
    counts = {int(c): v["count"] for c, v in rti["status_counts"].items()}
    assert sum(counts.values()) == rti["steps"]
    assert counts[statuses.CERTIFIED] == rti["certified_steps"]


def test_figures_of_both_runs(runs, tmp_path):
    for name, (tr, metrics) in runs.items():
        (tmp_path / name).mkdir()
        paths = write_figures(tr, CONFIG, metrics, tmp_path / name)
        pngs = [p for p in paths if p.suffix == ".png"]
        assert len(pngs) >= 4  # Figs. 1-4: angles, eps, rates, torques
        for p in pngs:
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
