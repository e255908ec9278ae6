"""The repository's CMakeLists.txt: the CTest suites of the QP runtime and of the controller's C,
plus a generated controller."""
import subprocess

import pytest

from attitude_nmpc import cli

from helpers.paths import PAPER_TOML, REPO

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each


def run(*command, cwd=None):
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_top_level_build_runs_the_runtime_tests_and_builds_a_controller(tmp_path):
    controller = tmp_path / "paper_quad"
    assert cli.main(["generate", str(PAPER_TOML), "-o", str(controller)]) == 0
    build = tmp_path / "build"
    run("cmake", "-S", str(REPO), "-B", str(build), f"-DCONTROLLER_DIR={controller}")
    run("cmake", "--build", str(build), "-j", "2")
    assert (build / "controller" / "libpaper_quad.a").is_file()
    out = run("ctest", "--test-dir", str(build), "--output-on-failure")
    assert "100% tests passed" in out
    suites = ("qp_double", "qp_float", "rti_double_full", "rti_float_full",
              "rti_double_no_qp_iterations", "rti_float_no_qp_iterations",
              "rti_double_disturbance", "rti_float_disturbance")
    assert all(suite in out for suite in suites), out


def test_a_controller_dir_without_cmakelists_is_a_clear_error(tmp_path):
    done = subprocess.run(["cmake", "-S", str(REPO), "-B", str(tmp_path / "build"),
                           f"-DCONTROLLER_DIR={tmp_path}"], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode != 0
    assert "has no CMakeLists.txt" in done.stderr
