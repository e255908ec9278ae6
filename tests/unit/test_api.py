"""The Python API's checks before any work: an uncertified design and an unknown backend."""
import pytest

from attitude_nmpc import api
from attitude_nmpc.codegen.rti import GenerateError

from helpers.paths import PAPER_TOML


def test_generate_refuses_an_uncertified_design_unless_forced(tmp_path):
    text = PAPER_TOML.read_text(encoding="utf-8").replace(
        "K_angle = [-0.5, -0.5, -0.5]", "K_angle = [-4.0, -4.0, -4.0]")
    assert "K_angle = [-4.0" in text
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    config = api.load_config(path)
    assert api.refusals(config)  # the invariance LMI fails for this tuning
    with pytest.raises(GenerateError, match="is not certified: certificate"):
        api.generate(config, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_generate_names_the_backends_it_knows(tmp_path):
    with pytest.raises(GenerateError, match="unknown backend 'acados'; choose one of rti, ipopt"):
        api.generate(api.load_config(PAPER_TOML), tmp_path, backend="acados")
