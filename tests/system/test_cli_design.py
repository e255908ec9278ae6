"""`attitude-nmpc design`: the --json contract, the exit codes, and the installed package."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from attitude_nmpc.cli import main
from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design

REPO = Path(__file__).resolve().parents[2]
PAPER_TOML = REPO / "examples" / "paper.toml"
PAPER_TEXT = PAPER_TOML.read_text(encoding="utf-8")

CONTRACT = {"C": (3,), "M": (3,), "eps_max": (), "L": (), "K": (3, 6), "Q": (6, 6),
            "P": (6, 6), "R_star": (6, 6), "R": (3, 3)}


def run_json(capsys, path) -> tuple[int, dict]:
    code = main(["design", str(path), "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def write(tmp_path, text, name="config.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_json_contract(capsys):
    code, report = run_json(capsys, PAPER_TOML)
    assert code == 0
    for key, shape in CONTRACT.items():
        assert np.shape(report[key]) == shape, key
        assert np.all(np.isfinite(np.asarray(report[key], dtype=float))), key
    d = design(load_config(PAPER_TOML))
    for key in ("C", "M", "K", "Q", "R", "R_star"):
        np.testing.assert_array_equal(report[key], getattr(d, key), err_msg=key)
    assert report["eps_max"] == d.eps_max and report["L"] == d.L
    # P is the terminal weight in use: the discrete one by default, both given as extras.
    assert report["terminal_weight"] == "discrete"
    np.testing.assert_array_equal(report["P"], d.P_discrete)
    np.testing.assert_array_equal(report["P_continuous"], d.P_continuous)
    # SI units: Table 1 (corrected) values, to the precision they are printed with.
    np.testing.assert_allclose(report["C"], [14.053e-6, 14e-6, 22e-6], rtol=1e-4)
    assert report["eps_max"] == pytest.approx(8.3047, abs=5e-5)

    certificates = report["certificates"]
    assert len(certificates) >= 12
    for name, entry in certificates.items():
        assert set(entry) == {"holds", "margin"}, name
        assert isinstance(entry["holds"], bool) and entry["holds"], name
        assert isinstance(entry["margin"], float) and entry["margin"] >= 0, name
    assert certificates["C3_invariance_lmi"]["margin"] == pytest.approx(0.3916, abs=1e-4)
    by_weight = report["sampled_decrease_by_terminal_weight"]
    assert by_weight["continuous"]["holds"] is False and by_weight["discrete"]["holds"]


def test_readable_report(capsys):
    assert main(["design", str(PAPER_TOML)]) == 0
    out = capsys.readouterr().out
    for text in ("eps_max (20)  8.3047", "L (23)        9.9911e-08", "P continuous (37)",
                 "P discrete (docs/method.md §7)", "terminal weight in use: discrete",
                 "PASS  C3_invariance_lmi", "FAIL  continuous", "all certificates hold"):
        assert text in out, text
    # eps (33) at 0, 50 % and 90 % of the 5 deg limit: the angle room binds.
    assert "phi_d =   2.50 deg: eps = 0.043633  (angle term binds)" in out
    assert "phi_d =   4.50 deg: eps = 0.0087266  (angle term binds)" in out


def test_exit_1_when_a_certificate_fails(tmp_path, capsys):
    path = write(tmp_path, PAPER_TEXT.replace("[controller]\n",
                                              '[controller]\nterminal_weight = "continuous"\n'))
    code, report = run_json(capsys, path)
    assert code == 1
    assert report["terminal_weight"] == "continuous"
    np.testing.assert_array_equal(report["P"], report["P_continuous"])
    failed = [n for n, c in report["certificates"].items() if not c["holds"]]
    assert failed == ["sampled_decrease"]
    assert report["certificates"]["sampled_decrease"]["margin"] < 0

    underdamped = write(tmp_path, PAPER_TEXT.replace("K_angle = [-0.5, -0.5, -0.5]",
                                                     "K_angle = [-4.0, -4.0, -4.0]"),
                        name="underdamped.toml")
    assert main(["design", str(underdamped)]) == 1
    assert "FAIL  C3_invariance_lmi" in capsys.readouterr().out


def test_exit_2_for_a_bad_config(tmp_path, capsys):
    path = write(tmp_path, PAPER_TEXT.replace("rate_max = 2.0", "rate_max = -1.0"))
    assert main(["design", str(path), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (f"attitude-nmpc: error: {path}: constraints.rate_max = -1.0: "
                               "must be > 0\n")


def _copy_source_tree(destination: Path):
    """The repository's files, without its git data and local build output, so that the
    build writes into tmp_path and not into the repository."""
    output = shutil.ignore_patterns(".git", "build", "dist", "*.egg-info", "__pycache__",
                                    ".pytest_cache", ".hypothesis", ".venv", "venv", "out",
                                    "runs")

    def ignore(folder, names):  # generator/build is the package's build stage, not output
        ignored = output(folder, names)
        return ignored - {"build"} if Path(folder) == REPO / "generator" else ignored

    shutil.copytree(REPO, destination, ignore=ignore)


@pytest.mark.slow
def test_pip_install_into_a_fresh_venv(tmp_path):
    """`pip install .` works offline, and the installed command runs from elsewhere and
    finds the templates and the C runtime inside the installed package."""
    source, venv, elsewhere = tmp_path / "source", tmp_path / "venv", tmp_path / "elsewhere"
    _copy_source_tree(source)
    elsewhere.mkdir()
    # System site packages: casadi and the build backend come from this machine, no network.
    # No pip of its own either: the machine's pip and setuptools (>= 68, the test extra)
    # run in the venv, where the venv's bundled older setuptools would shadow them.
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip",
                    str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--disable-pip-version-check", str(source)],
                   check=True, timeout=600, cwd=elsewhere, env=env)

    result = subprocess.run([str(venv / "bin" / "attitude-nmpc"), "design", str(PAPER_TOML),
                             "--json"], capture_output=True, text=True, timeout=300,
                            cwd=elsewhere, env=env)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["eps_max"] == pytest.approx(8.3047, abs=5e-5)
    assert all(c["holds"] for c in report["certificates"].values())

    probe = ("import attitude_nmpc, attitude_nmpc.resources as r; "
             "print(attitude_nmpc.__file__); print(r.templates_dir()); print(r.c_runtime_dir()); "
             "print(r.firmware_dir()); print(r.cmake_dir())")
    result = subprocess.run([str(python), "-c", probe], capture_output=True, text=True,
                            timeout=120, cwd=elsewhere, env=env)
    assert result.returncode == 0, result.stderr
    package, templates, c_runtime, firmware, cmake = (Path(line).resolve() for line in
                                                      result.stdout.splitlines())
    package_dir = package.parent
    assert package_dir.is_relative_to(venv.resolve())
    for folder in (templates, c_runtime, firmware, cmake):
        assert folder.parent == package_dir, folder
        assert any(folder.iterdir()), f"{folder} is empty"
    # target-report's sources: the firmware (with its board folder) and the toolchain file
    assert (firmware / "main.c").is_file() and (firmware / "mps2_an386" / "startup.c").is_file()
    assert (cmake / "arm-none-eabi-cortex-m4f.cmake").is_file()
    assert {"api.c", "nmpc_ipopt.h"} <= {p.name for p in (c_runtime / "ipopt").iterdir()}
    # the hand-written C of the RTI backend, in its folders (copied into every controller)
    assert (c_runtime / "qp" / "qcqp.c").is_file() and (c_runtime / "rti" / "api.c").is_file()
