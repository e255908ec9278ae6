"""Where the package's data folders are: installed (inside the package) or in a source tree.

    installed name            source tree
    templates/                templates/          Jinja2 templates of the generated C
    c_runtime/                c_runtime/          hand-written C copied into controllers
    firmware/                 examples/firmware/  the QEMU firmware of target-report
    cmake/                    cmake/              the Cortex-M4F toolchain file
"""
from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
# The folder of c_runtime/ whose C both backends copy into their controllers.
SHARED_FOLDER = "common"


def _find(installed: str, source: str | None = None) -> Path:
    for candidate in (_PACKAGE / installed, _PACKAGE.parent / (source or installed)):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"attitude_nmpc: cannot find its '{installed}' folder in "
                            f"{_PACKAGE} (installed) or '{source or installed}' next to it "
                            "(source tree): the installation is incomplete")


def templates_dir() -> Path:
    return _find("templates")


def c_runtime_dir() -> Path:
    return _find("c_runtime")


def firmware_dir() -> Path:
    return _find("firmware", "examples/firmware")


def cmake_dir() -> Path:
    return _find("cmake")
