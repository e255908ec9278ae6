"""Set-point scenarios (scenarios.py): the built-in `paper`, `steps` and `jumps`, and user CSV files
with every class of malformed input."""
import math
from dataclasses import replace

import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.simulation.scenarios import (SetpointError, by_name, from_csv, jumps, paper,
    steps)

from helpers.paths import PAPER_TOML

CONFIG = load_config(PAPER_TOML)
ANGLE_MAX = CONFIG.constraints.angle_max


def test_paper_is_15_s_within_80_percent_and_uses_the_range():
    s = paper(CONFIG)
    assert s.length == 1500
    eta_d = s.eta_d_sequence(s.length)
    assert np.max(np.abs(eta_d[:, :2])) <= 0.8 * ANGLE_MAX
    assert np.max(np.abs(eta_d[:, 2])) <= math.radians(30)
    # The sines are not a token reference: every axis goes beyond 70 % of its range.
    assert np.all(np.max(np.abs(eta_d[:, :2]), axis=0) > 0.7 * 0.8 * ANGLE_MAX)
    assert np.max(np.abs(eta_d[:, 2])) > 0.7 * math.radians(30)
    np.testing.assert_array_equal(eta_d[0], np.zeros(3))  # starts at the level rest state


def test_paper_is_held_for_0_1_s():
    s = paper(CONFIG)
    eta_d = s.eta_d_sequence(s.length)
    hold = round(0.1 / CONFIG.controller.sample_time)  # 10 samples
    starts = eta_d[::hold]
    np.testing.assert_array_equal(eta_d, np.repeat(starts, hold, axis=0))
    assert np.all(np.any(np.diff(starts, axis=0) != 0, axis=1))  # a new value every 0.1 s


def test_paper_is_deterministic_and_extends_for_longer_runs():
    np.testing.assert_array_equal(paper(CONFIG).setpoints, paper(CONFIG).setpoints)
    long = by_name("paper", CONFIG, 2500)
    assert long.length == 1500
    tail = long.eta_d_sequence(2500)[1500:]
    assert len(np.unique(tail[:, 0])) > 50  # still the smooth reference, not a frozen value
    np.testing.assert_array_equal(long.eta_d_sequence(1500), paper(CONFIG).eta_d_sequence(1500))


def test_paper_roll_and_pitch_scale_with_the_angle_limit_and_yaw_does_not():
    wide = replace(CONFIG, constraints=replace(CONFIG.constraints, angle_max_deg=20.0))
    np.testing.assert_allclose(paper(wide).setpoints, paper(CONFIG).setpoints * [4, 4, 1],
                               rtol=1e-14)


def test_steps_has_jumps_of_nearly_the_full_range_strictly_inside():
    s = steps(CONFIG)
    assert s.length == 1500
    eta_d = s.eta_d_sequence(s.length)
    assert np.max(np.abs(eta_d[:, :2])) < ANGLE_MAX
    jumps = np.abs(np.diff(eta_d, axis=0))
    assert np.max(jumps[:, 0]) >= 1.9 * ANGLE_MAX - 1e-12  # -0.95 -> +0.95 of the limit
    assert np.max(jumps[:, 1]) >= 1.9 * ANGLE_MAX - 1e-12
    assert np.max(jumps[:, 2]) > 0  # yaw jumps too
    assert len(np.nonzero(np.any(jumps > 0, axis=1))[0]) >= 10


def test_jumps_every_half_second_across_the_envelope_with_yaw_jumps_of_radians():
    s = by_name("jumps", CONFIG)
    assert s.length == 1500
    eta_d = s.eta_d_sequence(s.length)
    np.testing.assert_array_equal(eta_d[0], np.zeros(3))
    assert np.max(np.abs(eta_d[:, :2])) == pytest.approx(0.95 * ANGLE_MAX, rel=1e-12)
    hold = round(0.5 / CONFIG.controller.sample_time)
    changes = np.nonzero(np.any(np.diff(eta_d, axis=0) != 0, axis=1))[0] + 1
    np.testing.assert_array_equal(changes, np.arange(hold, 1500, hold))  # all axes, each jump
    jumps_ = np.abs(np.diff(eta_d[::hold], axis=0))[1:]
    assert np.all(np.max(jumps_[:, :2], axis=1) >= 1.45 * ANGLE_MAX)  # 0.95 + at least 0.5
    assert np.all(jumps_[:, 2] >= 3.0) and np.max(jumps_[:, 2]) > 5.0  # rad
    np.testing.assert_array_equal(jumps(CONFIG).setpoints, s.setpoints)  # deterministic


def test_unknown_scenario_name():
    with pytest.raises(ValueError, match="unknown scenario"):
        by_name("fig1", CONFIG)


def write(tmp_path, text, name="setpoints.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_file_rows_hold_until_the_next_row(tmp_path):
    path = write(tmp_path, "t,phi_d,theta_d,psi_d\n0,0,0,0\n0.3,0.05,-0.02,1.5\n"
                           "0.7,-0.01,0.08,0\n\n")
    s = from_csv(path, CONFIG)
    eta_d = s.eta_d_sequence(s.length)
    # 0.3 / 0.01 and 0.7 / 0.01 are not exact in binary: the rows must still start at their
    # own steps, 30 and 70.
    np.testing.assert_array_equal(eta_d[:30], np.zeros((30, 3)))
    np.testing.assert_array_equal(eta_d[30:70], np.tile([0.05, -0.02, 1.5], (40, 1)))
    np.testing.assert_array_equal(eta_d[70:], np.tile([-0.01, 0.08, 0.0], (len(eta_d) - 70, 1)))
    assert s.length == 170  # the last t plus 1 s
    np.testing.assert_array_equal(s.eta_d(10_000), [-0.01, 0.08, 0.0])  # holds forever


def test_file_with_spaces_bom_and_rows_between_samples(tmp_path):
    path = tmp_path / "sp.csv"
    path.write_bytes("\ufeff t , phi_d , theta_d , psi_d \r\n0, 0.01, 0, 0\r\n0.005, 0.02,"
                     " 0, 0\r\n0.012, 0.03, 0, 0\r\n".encode("utf-8"))
    s = from_csv(path, CONFIG)
    # Step k takes the last row with t <= k delta: step 1 (t = 0.01) sees the row of 0.005.
    np.testing.assert_allclose(s.eta_d_sequence(3)[:, 0], [0.01, 0.02, 0.03])


HEADER = "t,phi_d,theta_d,psi_d\n"
LIMIT = repr(ANGLE_MAX)


@pytest.mark.parametrize("text, line, message", [
    ("", 1, "empty file"),
    ("\n\n", 1, "empty file"),
    ("time,phi_d,theta_d,psi_d\n0,0,0,0\n", 1, "bad header"),
    ("t,phi_d,theta_d\n0,0,0\n", 1, "bad header"),
    ("t;phi_d;theta_d;psi_d\n0;0;0;0\n", 1, "bad header"),
    (HEADER, 2, "no set-point rows"),
    (HEADER + "0,0,0\n", 2, "expected 4 comma-separated values"),
    (HEADER + "0,0,0,0\n1,0,0,0,0\n", 3, "got 5"),
    (HEADER + "0,0,zero,0\n", 2, "theta_d = 'zero' is not a number"),
    (HEADER + "0,0,0,\n", 2, "psi_d = '' is not a number"),
    (HEADER + "0,nan,0,0\n", 2, "phi_d = 'nan' is not finite"),
    (HEADER + "0,0,0,inf\n", 2, "psi_d = 'inf' is not finite"),
    (HEADER + "0.5,0,0,0\n", 2, "the first row must have t = 0"),
    (HEADER + "-1,0,0,0\n", 2, "t = -1.0 is negative"),
    (HEADER + "0,0,0,0\n1,0,0,0\n1,0,0,0\n", 4, "t = 1.0 does not increase"),
    (HEADER + "0,0,0,0\n2,0,0,0\n\n1,0,0,0\n", 5, "does not increase"),
    (HEADER + "0,0,0,0\n1,0,0,0\n-1,0,0,0\n", 4, "negative"),
    (HEADER + "0,0,0,0\n1,0.09,0,0\n", 3, "|phi_d| = 0.09 rad"),
    (HEADER + f"0,0,-{LIMIT},0\n", 2, "|theta_d|"),  # exactly at the limit is not inside it
    (HEADER + f"0,{LIMIT},0,0\n", 2, "is not below the angle limit"),
])
def test_malformed_files_name_the_file_and_line(tmp_path, text, line, message):
    path = write(tmp_path, text, "bad_setpoints.csv")
    with pytest.raises(SetpointError) as info:
        from_csv(path, CONFIG)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}: ")
    assert message in str(info.value)


def test_yaw_has_no_limit(tmp_path):
    s = from_csv(write(tmp_path, HEADER + "0,0,0,3.0\n"), CONFIG)
    np.testing.assert_array_equal(s.eta_d(0), [0, 0, 3.0])


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(SetpointError, match="cannot read the file"):
        from_csv(tmp_path / "nothing.csv", CONFIG)
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(SetpointError, match="not a UTF-8 text file"):
        from_csv(binary, CONFIG)


def test_limit_message_gives_degrees(tmp_path):
    with pytest.raises(SetpointError) as info:
        from_csv(write(tmp_path, HEADER + f"0,{math.radians(6)},0,0\n"), CONFIG)
    assert "(6 deg) is not below the angle limit" in str(info.value)
    assert "(5 deg)" in str(info.value)
