"""`attitude-nmpc bench`: a short run of the C harness (no timing assertions: the speed
goals are reported by the benchmark, not tested)."""
import re

import numpy as np
import pytest

from attitude_nmpc import api, cli
from attitude_nmpc.config import load_config
from attitude_nmpc.verify import bench_rti as benchmark

from helpers.paths import CRAZYFLIE_TOML, PAPER_TOML

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each


def test_statistics():
    s = benchmark.Statistics.of([3.0, 1.0, 2.0, 10.0])
    assert (s.mean, s.median, s.min, s.max) == (4.0, 2.5, 1.0, 10.0)
    assert s.std == pytest.approx(np.std([3.0, 1.0, 2.0, 10.0]))


def test_bench_cli_one_row_per_horizon_and_precision(capsys):
    code = cli.main(["bench", str(PAPER_TOML), "--horizon", "3,5", "--samples", "30",
                     "--ipopt-samples", "2"])
    out = capsys.readouterr().out
    assert code == 0, out
    rows = [line.split() for line in out.splitlines()
            if re.match(r"\s*[35] (double|float) ", line)]
    assert [(r[0], r[1]) for r in rows] == [("3", "double"), ("3", "float"),
                                            ("5", "double"), ("5", "float")]
    for r in rows:
        generate_s, build_s, mean, median, minimum, maximum, std = map(float, r[2:9])
        assert generate_s > 0 and build_s > 0
        assert 0 < minimum <= median <= maximum and minimum <= mean <= maximum and std >= 0
        certified, steps = map(int, r[9].split("/"))
        assert steps == 30 and 0 <= certified <= 30
    # The replay in C reproduced the cffi closed loop's statuses on every step.
    assert "replay statuses differ" not in out
    assert out.count("ratio python-ipopt / C") == 2
    assert "goals median <= 10 us and max <= 50 us" in out
    ratios = re.findall(r"N = ([35]): max / median per scenario \(double; goal <= 4\): "
                        r"paper ([\d.]+) .*, steps ([\d.]+) .*, jumps ([\d.]+) ", out)
    assert [r[0] for r in ratios] == ["3", "5"]
    assert all(float(v) >= 1.0 for r in ratios for v in r[1:])


def test_bench_cli_rejects_a_bad_horizon(capsys):
    assert cli.main(["bench", str(PAPER_TOML), "--horizon", "5,500"]) == 2
    assert "--horizon 500" in capsys.readouterr().err


def test_a_delayed_configuration_is_benched_on_the_delayed_plant(capsys):
    """crazyflie.toml models a one-sample delay (input_delay_steps = 1) and its motors' 72 ms
    lag ([actuator]): the closed loops the harness replays have both on the plant, as
    target-report's firmware loop does. Without them the controller predicts a delay and a
    lag that are not there."""
    config = load_config(CRAZYFLIE_TOML)
    plant = benchmark.plant_for(config)
    assert plant.input_delay and plant.actuator_lag == 0.072
    paper_plant = benchmark.plant_for(load_config(PAPER_TOML))
    assert not paper_plant.input_delay and paper_plant.actuator_lag == 0.0
    code = cli.main(["bench", str(CRAZYFLIE_TOML), "--samples", "150", "--ipopt-samples", "2"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert ("paper scenario (the plant with the one-sample delay of input_delay_steps = 1) "
            "(the plant with the configured actuator lag, 72 ms)") in out
    assert "replay statuses differ" not in out
    simulated = api.simulate(config, "c-rti", "paper", steps=150,
                             plant=plant).metrics["certified_steps"]
    row = next(line.split() for line in out.splitlines() if re.match(r"\s*5 double ", line))
    assert row[9] == f"{simulated}/150"
