"""The stored reference of the nominal controller (examples/paper.toml, no [disturbance] or
other optional table): python-rti's torques on 300 steps of `steps`, and the generated
controller's rendered files, split into their text outside numeric literals (kept as a
digest) and the literals themselves (kept as numbers), so that a comparison can take the
text exactly and the numbers within their rounding.

Refresh it only with a deliberate change of the nominal controller, and say so in the commit:

    PYTHONPATH=tests python3 -m helpers.nominal_reference
"""
from __future__ import annotations

import hashlib
import json
import re

import numpy as np

from helpers.paths import PAPER_TOML, REPO

REFERENCE_DIR = REPO / "tests" / "data" / "nominal"
TORQUES_FILE = REFERENCE_DIR / "torques_steps_300.npy"
RENDERED_FILE = REFERENCE_DIR / "rendered_files.json"
STEPS = 300

# A C or CMake numeric literal that is not part of a name or of a hexadecimal number: digits
# with an optional fraction and exponent, and a type suffix (1.5f, 16u). Its sign stays text.
NUMBER = re.compile(r"(?<![\w.])(\d+\.\d*|\.\d+|\d+)([eE][-+]?\d+)?[fFuUlL]*(?![\w.])")


def split_literals(text: str) -> tuple[str, list[float]]:
    """The text with each numeric literal replaced by '#', and the literals' values."""
    values: list[float] = []

    def take(match: re.Match) -> str:
        values.append(float(match.group(1) + (match.group(2) or "")))
        return "#"

    return NUMBER.sub(take, text), values


def nominal_torques() -> np.ndarray:
    from attitude_nmpc.config import load_config
    from attitude_nmpc.controllers.python_rti import PythonRtiController
    from attitude_nmpc.simulation.closed_loop import run_closed_loop
    from attitude_nmpc.simulation.scenarios import steps

    config = load_config(PAPER_TOML)
    trajectory = run_closed_loop(config, PythonRtiController(config), steps(config),
                                 steps=STEPS, progress=False)
    return np.asarray(trajectory.u)


def rendered_files() -> dict[str, str]:
    from attitude_nmpc.codegen import rti as codegen_rti
    from attitude_nmpc.config import load_config

    return codegen_rti.render(load_config(PAPER_TOML), "paper_quad", "double")


def rendered_summary(files: dict[str, str]) -> dict[str, dict]:
    """Per file: the sha256 of its text outside the literals, and the literals. The package's
    version, which the files name, is left out: a release changes no controller."""
    from attitude_nmpc import __version__

    summary = {}
    for name in sorted(files):
        skeleton, values = split_literals(files[name].replace(__version__, "<version>"))
        summary[name] = {"text_sha256": hashlib.sha256(skeleton.encode()).hexdigest(),
                         "literals": values}
    return summary


def write() -> None:
    REFERENCE_DIR.mkdir(parents=True, exist_ok=True)
    np.save(TORQUES_FILE, nominal_torques())
    RENDERED_FILE.write_text(json.dumps(rendered_summary(rendered_files()), indent=0) + "\n")
    print(f"wrote {TORQUES_FILE.relative_to(REPO)} and {RENDERED_FILE.relative_to(REPO)}")


if __name__ == "__main__":
    write()
