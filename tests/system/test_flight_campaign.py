"""The campaign figure of issue 12 on examples/flight.toml (docs/method.md §11.1): the issue's
draws (actuator lag 0-30 ms not modelled, inertia mismatch, noise, the compensated one-sample
delay, a disturbance within the bound and a share at 1.5x it), on the first RUNS runs of the
seed the README quotes for 1000: no run within the bound diverges, the 95th percentile
steady-state offset is below 0.05 deg, and the lag margin covers the whole drawn range. The
paper's tuning with the same draws loses runs: the tuning, not the draws, makes the figure."""
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.simulation import campaign

from helpers.paths import EXAMPLES

pytestmark = pytest.mark.slow  # whole closed loops of the C controller: about 30 s

RUNS = 40


@pytest.fixture(scope="module")
def build_root(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


def test_the_flight_tuning_meets_the_campaign_figure(build_root):
    config = load_config(EXAMPLES / "flight.toml")
    report = campaign.run_campaign(config, RUNS, seed=0, workers=2, build_root=build_root,
                                   progress=False, delay_compensation=True)
    assert report["draws"]["actuator_lag_s"] == [0.0, 0.03]
    within = report["aggregate"]
    assert within["runs"] + report["aggregate_overload"]["runs"] == RUNS
    assert within["runs_diverged"] == 0
    assert within["steady_state_offset_deg"]["p95"] < 0.05
    # no divergence up to the largest lag drawn among these runs, which is close to 30 ms
    assert within["actuator_lag"]["smallest_diverged_s"] is None
    assert within["actuator_lag"]["largest_without_divergence_s"] > 0.028
    assert within["worst_constraint"]["ratio"] > 1.0  # printed, not bounded: the lag's cost


def test_the_paper_tuning_diverges_on_the_same_draws(build_root):
    config = load_config(EXAMPLES / "paper_disturbance.toml")
    report = campaign.run_campaign(config, 8, seed=0, workers=2, build_root=build_root,
                                   progress=False, delay_compensation=True)
    # seed 0: 2 of the 7 runs within the bound (the flight tuning: none of them)
    assert report["aggregate"]["runs_diverged"] >= 2
