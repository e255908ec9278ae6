"""Where the templates and the hand-written C runtime are, installed or in a source tree."""
from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _find(name: str) -> Path:
    for candidate in (_PACKAGE / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"attitude_nmpc: cannot find the '{name}' folder next to {_PACKAGE}")


def templates_dir() -> Path:
    return _find("templates")


def c_runtime_dir() -> Path:
    return _find("c_runtime")
