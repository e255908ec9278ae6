"""Without a [disturbance] table the controllers are exactly those before the disturbance
observer (issue 12): python-rti's torques bit for bit, and the generated controller's
rendered files (headers, model, README, CMake) byte for byte.

The torque digest was taken at commit 655850b (main before the observer); the rendered files'
digest after the step budget of issue 11 (the workspace's start_level, the per-step budget
constants), the renames of issue 10 (<NAME>_MULTIPLIER_STEPS, info.cost_decrease_failed) and
rung 3's fallback law of issue 11 (the model function ctc_terms, the FALLBACK_* constants, the
status message of FALLBACK_CTC and the README's sentence on it; the torques on `steps` are
unchanged: no rung-3 step there) and the default budget of two linearizations per step with
the back-off of 1e-2 (issue 11; the torques of these 300 steps did not change with it), and
the continuation of a budget exit with 3 multiplier steps per step (issue 11: the constant
KEPT_MULTIPLIER_MAX, <NAME>_MULTIPLIER_STEPS = 3; these 300 torques unchanged), and the
cheaper model code of issue 11 (the condensing, gradient and cost kernels, no null tests,
the RK4 step, alone and with its Jacobians, from the body-rate form of the dynamics: the
same values to rounding, the double lockstep's statuses and QP iterates unchanged), and the
back-offs of the state rows and of the terminal set apart, with the terminal set's at 5e-2
(issue 11: the constants STATE_TIGHTENING and TERMINAL_RADIUS_FACTOR;
the torques of these steps change with it), the QCQP workspace's kept first QP (issue 11:
<NAME>_SOLVER_STORAGE; the relaxed search after a failed hard one reuses it, the same
numbers bit for bit) and the hard QP's row extents (issue 11: the constant QP_ROW_END; the QP
skips the rows' structural zeros, the torques bit for bit unchanged), status 2's message
naming its three causes (issue 11), and the residual model's held entering constraints
(issue 11: <NAME>_SOLVER_STORAGE; these torques unchanged), and the workspace's scratch plan
`candidate` documented as also holding the linearization plan of the least-violation rule
(issue 11; these torques unchanged: no STATE_SOFT step here), and the least-violation
subproblem's slack weighted per stage (issue 11: the constant STATE_SLACK_WEIGHTS, all 1 by
default; these torques unchanged), and the CMake file's fused multiply-adds outside the model
code (issue 11: -ffp-contract=fast; it changes no python-rti torque, and no C result on
x86-64, whose baseline has no FMA instruction), and the work budget of issue 11 (the constant
MAX_WORK, 90 in paper.toml, info.work, the workspace's resume and resume_eta_d, the larger
SOLVER_STORAGE) with paper.toml's state-row back-off of 4e-2 (STATE_TIGHTENING; these 300
torques unchanged: neither binds on them).
Change them only with a deliberate change of the nominal controller, and say so.
"""
import hashlib

import numpy as np
import pytest

from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.scenarios import steps

from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # 300 steps of python-rti and a code generation (~3 s)

# sha256 of the 300 x 3 applied torques (float64, C order) on the `steps` scenario.
TORQUES_DIGEST = "1488203cb916b5a1430e0353cdaec529ea7cbb92fbb970ef57fba21167bb6692"
# sha256 over the rendered files, sorted by name: name, then text (UTF-8).
RENDERED_DIGEST = "8d54f875513e27106c482e4cab50937e916f22973d24d154ab73d8f2abcb59a5"


def test_python_rti_torques_are_bit_identical():
    config = load_config(PAPER_TOML)
    trajectory = run_closed_loop(config, PythonRtiController(config), steps(config),
                                 steps=300, progress=False)
    digest = hashlib.sha256(np.ascontiguousarray(trajectory.u).tobytes()).hexdigest()
    assert digest == TORQUES_DIGEST


def test_generated_files_are_byte_identical():
    config = load_config(PAPER_TOML)
    files = codegen_rti.render(config, "paper_quad", "double")
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode())
        h.update(files[name].encode())
    assert h.hexdigest() == RENDERED_DIGEST
    # and no observer is copied
    assert "observer.c" not in {p.name for p in codegen_rti.runtime_files(False)}
    assert "observer.c" in {p.name for p in codegen_rti.runtime_files(True)}
