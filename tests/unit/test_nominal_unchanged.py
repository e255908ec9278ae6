"""Without an optional table the controller stays the one of the stored reference
(tests/helpers/nominal_reference.py): python-rti's torques, and the generated files' text
outside their numeric literals exactly and the literals to their rounding."""
import json

import numpy as np
import pytest

from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.config import load_config

from helpers.nominal_reference import (RENDERED_FILE, TORQUES_FILE, nominal_torques,
                                       rendered_files, rendered_summary)
from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # 300 steps of python-rti and a code generation (~3 s)

# The torques follow the CPU's BLAS kernel in their last bits (numpy's products in the
# condensing): measured at most 5.8e-14 u_max from the reference among OpenBLAS's Haswell,
# SkylakeX, Zen, Sandybridge, Nehalem and Prescott kernels. A change of the controller moves
# them by far more.
TORQUE_TOLERANCE = 1e-12
# A literal is a design figure or a constant: its last bits may follow the CPU's LAPACK.
LITERAL_TOLERANCE = 1e-12


def test_python_rti_torques_match_the_reference():
    u_max = np.array(load_config(PAPER_TOML).constraints.torque_max)
    reference = np.load(TORQUES_FILE)
    torques = nominal_torques()
    assert torques.shape == reference.shape
    assert np.max(np.abs(torques - reference) / u_max) <= TORQUE_TOLERANCE


def test_generated_files_match_the_reference():
    reference = json.loads(RENDERED_FILE.read_text())
    rendered = rendered_summary(rendered_files())
    assert sorted(rendered) == sorted(reference)
    for name, expected in reference.items():
        got = rendered[name]
        assert got["text_sha256"] == expected["text_sha256"], f"{name}: text outside literals"
        a, b = np.array(got["literals"]), np.array(expected["literals"])
        assert a.shape == b.shape, f"{name}: number of literals"
        assert np.all(np.abs(a - b) <= LITERAL_TOLERANCE * np.maximum(np.abs(a), np.abs(b))), \
            f"{name}: literals {np.flatnonzero(np.abs(a - b) > LITERAL_TOLERANCE * np.abs(b))}"


def test_no_observer_without_the_table():
    assert "observer.c" not in {p.name for p in codegen_rti.runtime_files(False)}
    assert "observer.c" in {p.name for p in codegen_rti.runtime_files(True)}
