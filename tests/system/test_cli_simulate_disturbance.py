"""`simulate --disturbance a,b,c --plant-inertia-scale a,b,c`, and the estimate's columns of
trajectory.csv with a [disturbance] table (issue 12)."""
import json

import numpy as np
import pytest

from attitude_nmpc import cli
from attitude_nmpc.simulation.trajectory_io import (COLUMNS, DISTURBANCE_COLUMNS,
                                                    read_trajectory)

from helpers.disturbance import paper_with_disturbance
from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # the observer's design (about 3 s) and closed loops


def test_simulate_with_a_disturbance_writes_the_estimate(tmp_path, capsys):
    config = paper_with_disturbance(tmp_path)
    out = tmp_path / "run"
    code = cli.main(["simulate", str(config), "--controller", "python-rti", "--samples", "40",
                     "--disturbance", "8.6e-4,-8.6e-4,3.4e-4",
                     "--plant-inertia-scale", "1.3,0.7,1.3", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "mean angle error over the last 0.5 s" in printed
    assert "disturbance estimate at the end" in printed
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == COLUMNS + DISTURBANCE_COLUMNS
    table = read_trajectory(out)
    assert table["d_phi"][0] == 0.0  # the estimate starts at zero
    assert table["d_phi"][-1] > 0.0 > table["d_theta"][-1] and table["d_psi"][-1] > 0.0
    plant = json.loads((out / "metrics.json").read_text())["plant"]
    assert plant["disturbance"] == [8.6e-4, -8.6e-4, 3.4e-4]
    assert plant["inertia_mismatch"] == [1.3, 0.7, 1.3]


def test_without_the_table_the_columns_are_unchanged(tmp_path):
    runs = {}
    for name, torque in (("pushed", "1e-4,0,0"), ("calm", "0,0,0")):
        code = cli.main(["simulate", str(PAPER_TOML), "--controller", "ctc", "--samples", "5",
                         "--disturbance", torque, "--out", str(tmp_path / name)])
        assert code == 0
        header = (tmp_path / name / "trajectory.csv").read_text().splitlines()[0].split(",")
        assert tuple(header) == COLUMNS
        runs[name] = read_trajectory(tmp_path / name)
    # the plant felt the torque on roll only: over 4 samples at rest (CTC holds zero)
    # dphi grows by about d t / J_x = 1e-4 * 0.04 / 1.4e-5 = 0.29 rad/s, less the CTC's reaction
    assert runs["pushed"]["dphi"][-1] > 0.05 > abs(runs["calm"]["dphi"][-1])
    np.testing.assert_array_equal(runs["pushed"]["dtheta"], runs["calm"]["dtheta"])


@pytest.mark.parametrize("bad", ["1e-4,0", "a,b,c", "1e-4,nan,0"])
def test_a_bad_disturbance_is_a_usage_error(bad, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["simulate", str(PAPER_TOML), "--controller", "ctc", "--disturbance", bad])
    assert exc.value.code == 2
    assert "--disturbance" in capsys.readouterr().err


def test_a_bad_inertia_scale_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["simulate", str(PAPER_TOML), "--controller", "ctc",
                  "--plant-inertia-scale", "1,0,1"])
    assert exc.value.code == 2
