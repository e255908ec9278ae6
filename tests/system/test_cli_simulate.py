"""`attitude-nmpc simulate`: files, figures, options and clear errors."""
import json

import matplotlib.image
import numpy as np
import pytest

from attitude_nmpc import cli, statuses
from attitude_nmpc.controllers import registry
from attitude_nmpc.simulation.plots import FIGURES

from helpers.paths import PAPER_TOML

HEADER = ("t,phi,theta,psi,dphi,dtheta,dpsi,u_phi,u_theta,u_psi,phi_d,theta_d,psi_d,eps,"
          "status,solve_us")


def simulate(*args):
    return cli.main(["simulate", str(PAPER_TOML), "--controller", "ctc", *map(str, args)])


def test_simulate_writes_the_run_and_prints_a_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert simulate("--samples", 60, "--out", out) == 0
    printed = capsys.readouterr().out
    assert "ctc on paper (paper_quad), 60 steps" in printed
    assert "RMS angle error phi/theta/psi" in printed and "Table 2" in printed
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0] == HEADER and len(lines) == 61
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["steps"] == 60 and metrics["controller"] == "ctc"
    assert metrics["status_counts"][str(statuses.FALLBACK_LAW)]["count"] == 60
    assert not (out / "fig1_angles.png").exists()  # figures only with --plot


def test_default_is_the_whole_paper_scenario(tmp_path):
    assert simulate("--out", tmp_path) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["steps"] == 1500 and metrics["scenario"] == "paper"


def test_plot_writes_the_figures_and_the_timing_table(tmp_path, capsys):
    assert simulate("--scenario", "steps", "--samples", 400, "--out", tmp_path, "--plot") == 0
    printed = capsys.readouterr().out
    for name, _ in FIGURES:
        path = tmp_path / name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
        # The curves are drawn in colour, the axes, limits and text in black and grey: a
        # figure without its curves has only the legend swatches (at most ~350 coloured pixels).
        rgb = matplotlib.image.imread(path)[:, :, :3]
        assert np.sum(rgb.max(axis=2) - rgb.min(axis=2) > 0.25) > 1000
    timing = (tmp_path / "timing.txt").read_text()
    assert "paper (Python + IPOPT)     54.000   30.900   93.700   10.000" in timing
    assert timing.splitlines()[2] in printed


def test_plant_options_reach_the_run(tmp_path):
    assert simulate("--samples", 20, "--out", tmp_path, "--inertia-mismatch", 2, 1, 0.5,
                    "--gyro-noise", 0.01, "--angle-noise", 0.001, "--input-delay",
                    "--seed", 5) == 0
    plant = json.loads((tmp_path / "metrics.json").read_text())["plant"]
    assert plant["inertia_mismatch"] == [2.0, 1.0, 0.5]
    assert plant["gyro_noise"] == 0.01 and plant["angle_noise"] == 0.001
    assert plant["input_delay"] is True and plant["seed"] == 5
    first_torque = (tmp_path / "trajectory.csv").read_text().splitlines()[1].split(",")[7:10]
    assert first_torque == ["0.0", "0.0", "0.0"]  # the delayed input starts at zero


def test_setpoint_file(tmp_path):
    sp = tmp_path / "sp.csv"
    sp.write_text("t,phi_d,theta_d,psi_d\n0,0.02,0,0\n0.5,0,-0.03,0.5\n")
    assert simulate("--setpoints", sp, "--out", tmp_path / "run") == 0
    lines = (tmp_path / "run" / "trajectory.csv").read_text().splitlines()
    assert len(lines) == 1 + 150  # the last t plus 1 s
    row = dict(zip(HEADER.split(","), lines[51].split(",")))  # step 50, t = 0.5
    assert (float(row["phi_d"]), float(row["theta_d"]), float(row["psi_d"])) == (0, -0.03, 0.5)


def test_bad_setpoint_file_is_one_clear_error(tmp_path, capsys):
    sp = tmp_path / "bad_sp.csv"
    sp.write_text("t,phi_d,theta_d,psi_d\n0,0,0,0\n0.2,0.5,0,0\n")
    assert simulate("--setpoints", sp) == 2
    err = capsys.readouterr().err
    assert f"{sp}:3: |phi_d| = 0.5 rad" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_bad_config_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER_TOML.read_text().replace("rate_max = 2.0", "rate_max = -2.0"))
    assert cli.main(["simulate", str(bad), "--controller", "ctc"]) == 2
    assert "constraints.rate_max = -2.0: must be > 0" in capsys.readouterr().err


def test_plot_needs_out(capsys):
    assert simulate("--plot") == 2
    assert "--plot needs --out" in capsys.readouterr().err


def test_unavailable_controller_is_reported_without_traceback(monkeypatch, capsys):
    monkeypatch.setitem(registry.CONTROLLERS, "c-rti", "attitude_nmpc.controllers.no_such:make")
    assert cli.main(["simulate", str(PAPER_TOML), "--controller", "c-rti"]) == 2
    err = capsys.readouterr().err
    assert "controller 'c-rti' is not available" in err and "Traceback" not in err


def test_precision_is_refused_by_a_controller_without_it(capsys):
    assert simulate("--precision", "float") == 2
    assert "does not take the option(s) precision" in capsys.readouterr().err


def test_a_failing_controller_leaves_the_completed_steps(monkeypatch, tmp_path, capsys):
    (tmp_path / "breaks.py").write_text(
        "import numpy as np\n"
        "from attitude_nmpc.controllers.base import StepResult\n"
        "class Breaks:\n"
        "    name = 'breaks'\n"
        "    def reset(self):\n"
        "        self.k = 0\n"
        "    def step(self, x, eta_d):\n"
        "        self.k += 1\n"
        "        u = np.full(3, np.nan if self.k == 4 else 0.0)\n"
        "        return StepResult(u=u, status=0, eps=0.01, solve_us=1.0)\n"
        "def make(config):\n"
        "    return Breaks()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(registry.CONTROLLERS, "ctc", "breaks:make")
    assert simulate("--out", tmp_path / "run") == 1
    err = capsys.readouterr().err
    assert "stopped at step 3 (t = 0.03 s)" in err and "non-finite torque" in err
    lines = (tmp_path / "run" / "trajectory.csv").read_text().splitlines()
    assert len(lines) == 1 + 3
    assert not (tmp_path / "run" / "metrics.json").exists()


@pytest.mark.parametrize("args", [["--samples", "0"], ["--samples", "1.5"], ["--gyro-noise", "-1"],
                                  ["--angle-noise", "nan"], ["--inertia-mismatch", "1", "0", "1"],
                                  ["--scenario", "steps", "--setpoints", "x.csv"],
                                  ["--scenario", "fig1"], ["--precision", "half"]])
def test_bad_options_are_usage_errors(args, capsys):
    with pytest.raises(SystemExit) as info:
        simulate(*args)
    assert info.value.code == 2
    assert "usage:" in capsys.readouterr().err


def test_every_option_has_help():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices["simulate"]
    options = [a for a in sub._actions if a.dest != "help"]
    assert {a.dest for a in options} >= {
        "config", "controller", "scenario", "setpoints", "samples", "out", "plot", "precision",
        "inertia_mismatch", "gyro_noise", "angle_noise", "input_delay", "seed"}
    assert all(a.help and len(a.help) > 15 for a in options)


def test_steps_is_a_deprecated_alias_of_samples(tmp_path, capsys):
    # --steps N was the flag's name before 0.3.0 (`steps` is also a scenario); it stays one
    # release, with a warning on stderr, and means exactly --samples N.
    assert simulate("--samples", 7, "--out", tmp_path / "new") == 0
    assert "deprecated" not in capsys.readouterr().err
    assert simulate("--steps", 7, "--out", tmp_path / "old") == 0
    err = capsys.readouterr().err
    assert "--steps is deprecated" in err and "use --samples" in err
    for run in ("new", "old"):
        assert len((tmp_path / run / "trajectory.csv").read_text().splitlines()) == 1 + 7
        assert json.loads((tmp_path / run / "metrics.json").read_text())["steps"] == 7


def test_samples_and_its_alias_together_are_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        simulate("--samples", 5, "--steps", 5)
    assert info.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["campaign", "bench", "verify", "target-report"])
def test_every_command_that_runs_samples_takes_samples_and_the_old_alias(command):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    by_option = {o: a for a in sub._actions for o in a.option_strings}
    assert by_option["--samples"].dest == by_option["--steps"].dest == "samples"
    required = ["--runs", "1"] if command == "campaign" else []
    assert sub.parse_args(["x.toml", *required, "--samples", "12"]).samples == 12
    if command == "bench":
        assert by_option["--ipopt-steps"].dest == by_option["--ipopt-samples"].dest
