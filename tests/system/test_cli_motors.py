"""`--plant motors`, `--motor-time-constant` and `--controller pid` on the command line: the
run's metrics and the clear refusals."""
import json

import pytest

from attitude_nmpc import cli

from helpers.paths import CRAZYFLIE_TOML, PAPER_TOML


def test_the_pid_on_the_motors_writes_their_saturation(tmp_path, capsys):
    assert cli.main(["simulate", str(CRAZYFLIE_TOML), "--controller", "pid", "--plant",
                     "motors", "--scenario", "steps", "--samples", "300",
                     "--motor-time-constant", "0.05", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "motors M1-M4 saturated" in printed and "time constant 50 ms" in printed
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["controller"] == "pid"
    assert metrics["motors"]["time_constant"] == 0.05
    assert metrics["motors"]["ticks_per_sample"] == 10
    shares = metrics["motor_saturated_share"]
    assert len(shares) == 4 and all(0 <= s <= 1 for s in shares)
    assert all(t <= 0.12 for t in metrics["motors"]["max_thrust"])  # thrust_max
    assert len(metrics["settled_rms_angle_error_deg"]) == 3


def test_the_body_torque_plant_is_the_default(tmp_path):
    assert cli.main(["simulate", str(CRAZYFLIE_TOML), "--controller", "ctc", "--samples", "20",
                     "--out", str(tmp_path)]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert "motor_saturated_share" not in metrics and "motors" not in metrics


@pytest.mark.parametrize("config, args, message", [
    (CRAZYFLIE_TOML, ["--controller", "pid"], "needs --plant motors"),
    (PAPER_TOML, ["--controller", "ctc", "--plant", "motors"], r"needs a [motors] table"),
    (CRAZYFLIE_TOML, ["--controller", "ctc", "--motor-time-constant", "0.03"],
     "--motor-time-constant needs --plant motors"),
    (CRAZYFLIE_TOML, ["--controller", "pid", "--plant", "motors", "--input-delay"],
     "runs in the firmware's loop without it"),
])
def test_simulate_refuses(capsys, config, args, message):
    assert cli.main(["simulate", str(config), *args, "--samples", "5"]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--controller", "pid"], "needs --plant motors"),
    (["--plant", "motors", "--actuator-lag-ms", "0,10"], "no body-torque lag to draw"),
])
def test_campaign_refuses(tmp_path, capsys, args, message):
    assert cli.main(["campaign", str(CRAZYFLIE_TOML), "--runs", "2", "--out", str(tmp_path),
                     *args]) == 2
    assert message in capsys.readouterr().err


def test_a_pid_campaign_on_the_motors(tmp_path, capsys):
    """Three short runs (no C build): the report has the plant, the settled RMS per axis and
    the motors' shares, per run and over the runs; the PID drew no delay. The motors' time
    constant is the configuration's [actuator] one (crazyflie.toml: 72 ms)."""
    assert cli.main(["campaign", str(CRAZYFLIE_TOML), "--runs", "3", "--samples", "200",
                     "--controller", "pid", "--plant", "motors", "--workers", "1",
                     "--out", str(tmp_path)]) in (0, 1)
    report = json.loads((tmp_path / "campaign.json").read_text())
    assert report["controller"] == "pid"
    assert report["plant"] == {"motors": {"time_constant": 0.072}}
    assert report["draws"]["actuator_lag_s"] == [0.0, 0.0]
    assert all(not r["parameters"]["input_delay"] for r in report["runs_detail"])
    a = report["aggregate"]
    assert set(a["settled_rms_deg"]) == {"phi", "theta", "psi"}
    assert len(a["motor_saturated_share"]["mean"]) == 4
    assert "settled RMS per run" in capsys.readouterr().out
