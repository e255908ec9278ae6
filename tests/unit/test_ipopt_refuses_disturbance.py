"""The Ipopt backend has no disturbance observer: with a [disturbance] table, its controllers
(python-ipopt, c-ipopt) and `generate --backend ipopt` refuse the configuration with one clear
message instead of running an NLP that ignores d_hat (problem/ocp.py, check_no_disturbance)."""
import re

import pytest

from attitude_nmpc import cli
from attitude_nmpc.commands.outcome import EXIT_BAD_INPUT
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.registry import ControllerUnavailable, make_controller
from attitude_nmpc.problem.ocp import DisturbanceUnsupported, check_no_disturbance

from helpers.disturbance import paper_with_disturbance
from helpers.paths import PAPER_TOML

MESSAGE = "the ipopt backend (python-ipopt, c-ipopt) carries no disturbance observer"


def test_the_check_refuses_only_a_disturbance_table(tmp_path):
    check_no_disturbance(load_config(PAPER_TOML))  # no table: accepted
    with pytest.raises(DisturbanceUnsupported, match="rti backend"):
        check_no_disturbance(load_config(paper_with_disturbance(tmp_path)))


@pytest.mark.parametrize("controller", ["python-ipopt", "c-ipopt"])
def test_the_ipopt_controllers_refuse_a_disturbance_table(controller, tmp_path):
    config = load_config(paper_with_disturbance(tmp_path))
    with pytest.raises(ControllerUnavailable, match=re.escape(MESSAGE)):
        make_controller(controller, config)


@pytest.mark.slow  # the certificates run first (the observer's envelope grid): seconds
def test_generate_with_the_ipopt_backend_refuses_a_disturbance_table(tmp_path, capsys):
    toml = paper_with_disturbance(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["generate", str(toml), "--backend", "ipopt", "--out", str(out)]) \
        == EXIT_BAD_INPUT
    assert MESSAGE in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())
