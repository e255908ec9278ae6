"""The generated C controller with the default work budget at a longer horizon: the paper's
Table 1 values without an [rti] table at N = 10 (max_work "auto": 365 units, the QP's charges
scaled to n = 30, a relinearization 95 units), in double lockstep with python-rti through the
set-point jumps of `steps`, where the budget binds."""
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.problem import work_budget
from attitude_nmpc.simulation.scenarios import steps
from attitude_nmpc.verify import lockstep_rti as lockstep

from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # C builds and a closed loop of 760 steps


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    text = PAPER_TOML.read_text(encoding="utf-8").split("\n[rti]\n")[0] + "\n"
    path = tmp_path_factory.mktemp("auto_budget") / "table1_n10.toml"
    path.write_text(text.replace("horizon_steps = 5", "horizon_steps = 10"), encoding="utf-8")
    return load_config(path)


def test_double_lockstep_with_the_auto_budget_at_n_10(config, build_root):
    """Through the jumps across 95 % of the angle range (the first 760 steps of `steps`): the
    same statuses, iterations and multipliers in C and Python, the torques within the
    lockstep's tolerance, although the scaled charges stop searches (statuses 2)."""
    assert work_budget.max_work(config) == 365
    report = lockstep.double_lockstep(config, steps=760, build_root=build_root,
                                      scenario=steps(config), progress=False)
    assert report.steps == 760
    assert report.status_mismatches == 0
    assert report.first_iterate_difference is None
    assert report.qp_solves_c == report.qp_solves_python
    assert report.max_du_ratio <= lockstep.DOUBLE_TOLERANCE, report.summary()
    assert any(c.c_status != 0 for c in report.comparisons)
