"""`generate` refuses designs without a stability guarantee, unless --force (issue 7.4)."""
import re

import pytest

from attitude_nmpc import cli
from attitude_nmpc.config import load_config
from attitude_nmpc.api import refusals
from attitude_nmpc.design.generation_checks import MIN_TERMINAL_FRACTION

from helpers.paths import PAPER_TOML


def variant(tmp_path, **replacements):
    """examples/paper.toml with some `key = value` lines replaced."""
    text = PAPER_TOML.read_text()
    for key, value in replacements.items():
        text, count = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, flags=re.M)
        assert count == 1, key
    path = tmp_path / "variant.toml"
    path.write_text(text)
    return path


def test_the_paper_design_is_not_refused():
    assert refusals(load_config(PAPER_TOML)) == []


def test_gains_that_break_invariance_are_refused_unless_forced(tmp_path, capsys):
    # K_angle = -4 with K_rate = -0.8: A_K'S + SA_K has eigenvalue +5.76 (C3 fails).
    path = variant(tmp_path, K_angle="[-4.0, -4.0, -4.0]")
    out = tmp_path / "out"
    assert cli.main(["generate", str(path), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "refused" in err and "C3_invariance_lmi fails" in err and "--force" in err
    assert not out.exists()  # nothing written
    assert cli.main(["generate", str(path), "-o", str(out), "--force"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "C3_invariance_lmi fails" in err
    assert (out / "paper_quad_model.c").is_file()


def test_impossible_torque_limits_are_refused(tmp_path, capsys):
    # u_max = 1e-12 N m gives eps_max = 4.5e-8 (20): no terminal set to speak of.
    path = variant(tmp_path, torque_max="[1e-12, 1e-12, 1e-12]")
    reasons = refusals(load_config(path))
    assert any(r.startswith("impossible limits") for r in reasons)
    assert cli.main(["generate", str(path), "-o", str(tmp_path / "out")]) == 1
    assert f"below {MIN_TERMINAL_FRACTION:g} of the angle limit" in capsys.readouterr().err


@pytest.mark.parametrize("key, value, message", [
    ("horizon_steps", "0", "controller.horizon_steps = 0: must be >= 1"),
    ("sample_time", "0.0", "controller.sample_time = 0.0: must be > 0"),
])
def test_a_zero_horizon_or_sample_time_is_a_configuration_error(tmp_path, capsys, key, value,
                                                                 message):
    path = variant(tmp_path, **{key: value})
    for extra in ([], ["--force"]):  # not forceable: there is nothing to generate
        assert cli.main(["generate", str(path), "-o", str(tmp_path / "out"), *extra]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err
