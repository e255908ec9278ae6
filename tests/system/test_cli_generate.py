"""`attitude-nmpc generate`: output, names, precisions, backends and the error exits."""
from attitude_nmpc import backends, cli

from helpers.backends import unavailable
from helpers.paths import PAPER_TOML


def test_generate_with_a_name_and_float(tmp_path, capsys):
    out = tmp_path / "fw" / "ctrl"
    assert cli.main(["generate", str(PAPER_TOML), "-o", str(out), "--name", "other",
                     "--precision", "float"]) == 0
    printed = capsys.readouterr().out
    assert "other.h" in printed and "(rti, float)" in printed
    assert "typedef float other_real;" in (out / "other_config.h").read_text()
    assert "add_library(other STATIC" in (out / "CMakeLists.txt").read_text()


def test_default_name_is_the_configurations(tmp_path):
    assert cli.main(["generate", str(PAPER_TOML), "-o", str(tmp_path)]) == 0
    assert (tmp_path / "paper_quad.h").is_file() and (tmp_path / "paper_quad_model.c").is_file()


def test_bad_config_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER_TOML.read_text().replace("horizon_steps = 5", "horizon_steps = 0"))
    assert cli.main(["generate", str(bad), "-o", str(tmp_path / "out")]) == 2
    assert "controller.horizon_steps" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_invalid_name_exits_2(tmp_path, capsys):
    assert cli.main(["generate", str(PAPER_TOML), "-o", str(tmp_path), "--name", "9lives"]) == 2
    assert "invalid controller name '9lives'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_directory_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert cli.main(["generate", str(PAPER_TOML), "-o", str(blocker)]) == 2
    assert "not a directory" in capsys.readouterr().err
    assert cli.main(["generate", str(PAPER_TOML), "-o", str(blocker / "sub")]) == 2
    assert "cannot create the output directory" in capsys.readouterr().err


def test_ipopt_backend_missing_is_a_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(backends.BACKENDS, "ipopt",
                        unavailable(backends.BACKENDS["ipopt"], "generate"))
    assert cli.main(["generate", str(PAPER_TOML), "-o", str(tmp_path), "--backend",
                     "ipopt"]) == 2
    assert "the 'ipopt' backend is not available" in capsys.readouterr().err


def test_ipopt_backend_is_double_only(tmp_path, capsys):
    assert cli.main(["generate", str(PAPER_TOML), "-o", str(tmp_path), "--backend", "ipopt",
                     "--precision", "float"]) == 2
    assert "double precision only" in capsys.readouterr().err
