"""The backend protocol (attitude_nmpc.backends): every backend offers every role, with the
protocol's parameters, and refuses a precision it does not generate the same way."""
import inspect

import pytest

from attitude_nmpc import backends
from attitude_nmpc.codegen.rti import GenerateError
from attitude_nmpc.config import load_config

from helpers.paths import PAPER_TOML

# The leading parameters each role's function must take, in order (backends.py).
PARAMETERS = {
    "generate": ("config", "out_dir", "name", "precision"),
    "cdef": ("config", "name", "precision"),
    "controller": ("config", "precision", "build_root"),
    "verify": ("config", "precision", "steps", "build_root", "disturbance"),
    "bench": ("config", "horizons", "steps", "ipopt_steps"),
    "bench_report": ("results",),
}


@pytest.mark.parametrize("name", sorted(backends.BACKENDS))
@pytest.mark.parametrize("role", backends.ROLES)
def test_every_role_has_the_protocol_parameters(name, role):
    function = backends.BACKENDS[name].function(role)
    parameters = tuple(inspect.signature(function).parameters)
    assert parameters[:len(PARAMETERS[role])] == PARAMETERS[role]


@pytest.mark.parametrize("role, arguments", [
    ("generate", ("out", "paper_quad", "float")),
    ("cdef", ("paper_quad", "float")),
    ("verify", ("float", 10)),
])
def test_a_double_only_backend_refuses_float_before_any_work(role, arguments, tmp_path):
    assert backends.BACKENDS["ipopt"].precisions == ("double",)
    function = backends.BACKENDS["ipopt"].function(role)
    config = load_config(PAPER_TOML)
    if role == "generate":
        arguments = (tmp_path / "out", *arguments[1:])
    with pytest.raises(GenerateError, match="double precision only"):
        function(config, *arguments)
    assert not (tmp_path / "out").exists()
