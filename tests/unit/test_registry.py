"""Controllers by CLI name (controllers/registry.py) and the ctc baseline."""
import sys

import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers import registry
from attitude_nmpc.controllers.registry import ControllerUnavailable, make_controller
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import as_array, build_model

from helpers.paths import PAPER_TOML

CONFIG = load_config(PAPER_TOML)


def test_the_table_names_the_agreed_modules():
    assert registry.CONTROLLERS == {
        "python-ipopt": "attitude_nmpc.controllers.python_ipopt:make",
        "python-rti": "attitude_nmpc.controllers.python_rti:make",
        "c-rti": "attitude_nmpc.controllers.c_rti:make",
        "c-ipopt": "attitude_nmpc.controllers.c_ipopt:make",
        "ctc": "attitude_nmpc.controllers.ctc:make",
        "pid": "attitude_nmpc.controllers.pid:make",
    }


def test_ctc_is_the_saturated_law_of_model_py():
    controller = make_controller("ctc", CONFIG)
    assert controller.name == "ctc"
    model = build_model(CONFIG, design(CONFIG))
    x = np.array([0.02, -0.03, 0.1, 0.5, -0.4, 0.2])
    eta_d = np.array([0.05, 0.01, -0.2])
    result = controller.step(x, eta_d)
    np.testing.assert_array_equal(result.u, as_array(model.ctc(x, eta_d)))  # unsaturated here
    assert result.status == statuses.FALLBACK_LAW and result.solves == 0
    assert result.eps == design(CONFIG).eps(eta_d)
    assert result.solve_us > 0
    # Far from the set point the law asks for more than u_max: each axis is clipped.
    # (The yaw set point is a heading within half a turn of the vehicle's.)
    fast = np.array([0, 0, 0, 0, 0, -400.0])  # rad/s of yaw rate
    far = controller.step(fast, np.array([0.08, -0.08, 3.0]))
    raw = as_array(model.ctc(fast, [0.08, -0.08, 3.0]))
    u_max = np.array(CONFIG.constraints.torque_max)
    assert abs(raw[2]) > u_max[2]
    np.testing.assert_array_equal(far.u, np.clip(raw, -u_max, u_max))


def test_a_missing_controller_module_is_reported(monkeypatch):
    monkeypatch.setitem(registry.CONTROLLERS, "ghost", "attitude_nmpc.controllers.ghost:make")
    with pytest.raises(ControllerUnavailable, match="'ghost' is not available.*not part of"):
        make_controller("ghost", CONFIG)


def test_a_missing_dependency_is_reported(monkeypatch, tmp_path):
    (tmp_path / "needs_missing_dep.py").write_text("import no_such_package_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(registry.CONTROLLERS, "needy", "needs_missing_dep:make")
    with pytest.raises(ControllerUnavailable, match="needs the module 'no_such_package_xyz'"):
        make_controller("needy", CONFIG)
    sys.modules.pop("needs_missing_dep", None)


def test_a_missing_factory_and_an_unknown_name(monkeypatch):
    monkeypatch.setitem(registry.CONTROLLERS, "nofactory", "attitude_nmpc.controllers.ctc:build")
    with pytest.raises(ControllerUnavailable, match="no function 'build'"):
        make_controller("nofactory", CONFIG)
    with pytest.raises(ControllerUnavailable, match="unknown controller 'lqr'"):
        make_controller("lqr", CONFIG)


def test_options_reach_the_factory_or_are_refused(monkeypatch, tmp_path):
    with pytest.raises(ControllerUnavailable, match="'ctc' does not take the option.*precision"):
        make_controller("ctc", CONFIG, precision="float")
    (tmp_path / "takes_precision.py").write_text(
        "def make(config, *, precision='double'):\n    return (config.name, precision)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(registry.CONTROLLERS, "prec", "takes_precision:make")
    assert make_controller("prec", CONFIG, precision="float") == ("paper_quad", "float")
    assert make_controller("prec", CONFIG) == ("paper_quad", "double")
    sys.modules.pop("takes_precision", None)
