"""`attitude-nmpc compare`: differences between two runs written by simulate --out."""
import re

import pytest

from attitude_nmpc import cli
from attitude_nmpc.simulation.trajectory_io import read_trajectory

from helpers.paths import PAPER_TOML


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    base = ["simulate", str(PAPER_TOML), "--controller", "ctc", "--samples"]
    assert cli.main(base + ["200", "--out", str(root / "a")]) == 0
    assert cli.main(base + ["200", "--out", str(root / "b"), "--inertia-mismatch",
                            "1.3", "1.3", "1.3"]) == 0
    assert cli.main(base + ["120", "--out", str(root / "short")]) == 0
    return root


def table_row(text, column):
    """RMS and max of one column of the trajectory table."""
    match = re.search(rf"^{column}\s+(\S+)\s+(\S+)\s+(\S+)$", text, re.MULTILINE)
    return float(match.group(1)), float(match.group(2))


def test_differences_of_every_column(runs, capsys):
    assert cli.main(["compare", str(runs / "a"), str(runs / "b")]) == 0
    out = capsys.readouterr().out
    a, b = read_trajectory(runs / "a"), read_trajectory(runs / "b")
    diff = b["phi"] - a["phi"]
    rms, largest = table_row(out, "phi")
    assert rms == pytest.approx(float((diff**2).mean() ** 0.5), rel=1e-5)  # printed to 6 digits
    assert largest == pytest.approx(float(abs(diff).max()), rel=1e-5)
    assert largest > 0  # a heavier vehicle responds more slowly to the same law
    for column in ("t", "phi_d", "theta_d", "psi_d", "eps", "status"):
        assert table_row(out, column) == (0.0, 0.0)
    assert "status differs at 0 of 200 steps" in out
    assert re.search(r"^plant\.inertia_mismatch\[0\]\s+1\s+1\.3\s+0\.3$", out, re.MULTILINE)
    assert "different lengths" not in out


def test_identical_runs_have_no_differences(runs, capsys):
    assert cli.main(["compare", str(runs / "a"), str(runs / "a")]) == 0
    out = capsys.readouterr().out
    for column in ("phi", "u_psi", "dtheta"):
        assert table_row(out, column) == (0.0, 0.0)


def test_different_lengths_compare_the_common_prefix(runs, capsys):
    assert cli.main(["compare", str(runs / "short"), str(runs / "a")]) == 0
    out = capsys.readouterr().out
    assert "different lengths: comparing the first 120 steps only" in out
    assert "(120 steps)" in out and "(200 steps)" in out
    # The first 120 steps of the same run are the same.
    assert table_row(out, "phi") == (0.0, 0.0)
    assert re.search(r"^steps\s+120\s+200\s+80$", out, re.MULTILINE)


def test_missing_and_malformed_runs(runs, tmp_path, capsys):
    assert cli.main(["compare", str(tmp_path / "nowhere"), str(runs / "a")]) == 2
    assert "nowhere: not a run directory" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli.main(["compare", str(runs / "a"), str(empty)]) == 2
    assert "trajectory.csv: cannot read" in capsys.readouterr().err
    broken = tmp_path / "broken"
    broken.mkdir()
    lines = (runs / "a" / "trajectory.csv").read_text().splitlines()
    (broken / "trajectory.csv").write_text("\n".join(lines[:5] + ["1,2,3"]) + "\n")
    (broken / "metrics.json").write_text((runs / "a" / "metrics.json").read_text())
    assert cli.main(["compare", str(runs / "a"), str(broken)]) == 2
    err = capsys.readouterr().err
    assert "trajectory.csv:6: expected 16 values, got 3" in err and "Traceback" not in err
    (broken / "trajectory.csv").write_text((runs / "a" / "trajectory.csv").read_text())
    (broken / "metrics.json").write_text("{}")
    assert cli.main(["compare", str(runs / "a"), str(broken)]) == 2
    assert "metrics.json: missing key(s) steps" in capsys.readouterr().err
