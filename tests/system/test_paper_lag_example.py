"""examples/paper_lag.toml: the paper's vehicle and Table 1 tuning with the motors' lag in the
model (issue 25's lagged paper configuration, scripts/figures.py `campaign-paper-lag`). It is
examples/paper.toml plus its [actuator] table, its design is certified with and without the
one-sample delay (the delay-compensated campaign builds both), it generates, and on the first
runs of the campaign's seed 0 (the true lag drawn in 0.5-2x the modeled 72 ms) no run
diverges or leaves a limit by 1.5x."""
import pytest

from attitude_nmpc import api, cli
from attitude_nmpc.config import load_config
from attitude_nmpc.simulation import campaign

from helpers.paths import EXAMPLES, PAPER_TOML

PAPER_LAG_TOML = EXAMPLES / "paper_lag.toml"


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_LAG_TOML)


def test_it_is_the_paper_s_configuration_with_the_lag(config):
    paper = load_config(PAPER_TOML)
    assert config.actuator.time_constant == (0.072, 0.072, 0.072)
    assert config.disturbance is None
    for part in ("vehicle", "constraints", "controller", "rti"):
        assert getattr(config, part) == getattr(paper, part), part


@pytest.mark.parametrize("delay", [0, 1])
def test_its_design_is_certified_with_and_without_the_delay(config, delay):
    certification = api.certify(config.with_changes(input_delay_steps=delay))
    assert certification.all_hold, [c.name for c in certification.certificates
                                     if not c.holds]
    assert api.refusals(config.with_changes(input_delay_steps=delay)) == []


def test_it_generates(tmp_path):
    out = tmp_path / "out"
    assert cli.main(["generate", str(PAPER_LAG_TOML), "-o", str(out)]) == 0
    assert any(out.glob("*.c")) and any(out.glob("*.h"))


@pytest.mark.slow  # 20 closed loops of the C controller: about 10 s on 2 workers
def test_the_first_campaign_runs_keep_the_vehicle(config, tmp_path):
    runs = 20
    modeled = campaign.configured_lag(config)
    ranges = campaign.DrawRanges(lag_range=(0.5 * modeled, 2.0 * modeled),
                                 configured_lag=modeled)
    report = campaign.run_campaign(config, runs, seed=0, workers=2, build_root=tmp_path,
                                   progress=False, delay_compensation=True, ranges=ranges)
    within = report["aggregate"]
    assert report["aggregate_overload"] is None  # no [disturbance] table: no overload runs
    assert within["runs"] == runs
    assert within["runs_diverged"] == 0
    assert within["failed_by_reason"]["limit"] == 0
    # seed 0's first 20 runs draw lags up to 1.97x the modeled one: none diverges below it
    margin = within["actuator_lag"]
    assert margin["smallest_diverged_s"] is None
    assert margin["largest_ratio_without_divergence"] > 1.9
