"""The step's work budget by default (problem/work_budget.py, docs/method.md §8.11): a
configuration without an [rti] table gets the budget of its horizon, "none" is spelled out
and warned about, an explicit number overrides, and the envelope `design` prints."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from attitude_nmpc.config import ConfigError, load_config
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.problem import work_budget
from attitude_nmpc.reference import qp
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.scenarios import steps as steps_scenario
from helpers.paths import PAPER_TOML

# examples/paper.toml without its [rti] table: the paper's Table 1 values as a user writes them
TABLE_1 = PAPER_TOML.read_text(encoding="utf-8").split("\n[rti]\n")[0] + "\n"


def table_1(tmp_path, horizon: int = 5, rti: str = ""):
    path = tmp_path / f"table1_{horizon}.toml"
    text = TABLE_1.replace("horizon_steps = 5", f"horizon_steps = {horizon}")
    path.write_text(text + (f"\n[rti]\n{rti}" if rti else ""), encoding="utf-8")
    return load_config(path)


def test_without_an_rti_table_the_budget_is_paper_tomls(tmp_path):
    """At N = 5 the auto budget is the 90 units and the 4 % margin of examples/paper.toml,
    and its envelope is within the 150,000 instructions of issue 11."""
    config = table_1(tmp_path)
    paper = load_config(PAPER_TOML)
    assert work_budget.max_work(config) == paper.rti.max_work == 90
    assert config.rti.state_backoff == paper.rti.state_backoff == 4e-2
    envelope = work_budget.envelope(config)
    assert envelope.setting == "auto" and envelope.instructions <= 150_000
    assert work_budget.warning(config) is None


def test_the_auto_budget_follows_the_horizon(tmp_path):
    """The budget covers one QP at a multiplier with half the rows as its warm start and 8
    iterations, in the charges of the subproblem's size, so it grows with the horizon; so does
    the charge of a relinearization, 40 at N = 5."""
    budgets = [work_budget.auto_work(N) for N in range(1, 41)]
    assert all(b <= c for b, c in zip(budgets, budgets[1:]))
    for N in (5, 10, 20):
        c = qp.work_charges(3 * N, 6)
        assert work_budget.auto_work(N) == (c.qp + c.hessian + 2 * N * c.warm_start
                                            + work_budget.AUTO_ITERATIONS * c.iteration)
        assert work_budget.max_work(table_1(tmp_path, N)) == work_budget.auto_work(N)
    assert work_budget.linearization_work(5) == 40
    assert work_budget.linearization_work(10) > 2 * 40
    envelopes = [work_budget.envelope(table_1(tmp_path, N)).instructions for N in (5, 10, 20)]
    assert envelopes == sorted(envelopes)


def test_an_explicit_budget_overrides_and_none_is_warned_about(tmp_path):
    explicit = table_1(tmp_path, 10, "max_work = 120\n")
    assert work_budget.max_work(explicit) == 120
    assert work_budget.envelope(explicit).setting == "explicit"
    none = table_1(tmp_path, 5, 'max_work = "none"\n')
    assert work_budget.max_work(none) == qp.UNLIMITED_WORK
    assert work_budget.envelope(none).instructions is None
    assert "no work budget" in work_budget.warning(none)


def test_a_budget_below_a_relinearization_is_refused(tmp_path):
    """A step whose set point changed while its QP was stopped relinearizes first: an explicit
    budget that cannot cover it is a configuration error naming the charge."""
    needed = work_budget.linearization_work(10)
    with pytest.raises(ConfigError, match=f"at least {needed}"):
        work_budget.max_work(table_1(tmp_path, 10, f"max_work = {needed - 1}\n"))
    assert work_budget.max_work(table_1(tmp_path, 10, f"max_work = {needed}\n")) == needed


def test_the_lag_s_nine_states_scale_the_models_as_measured():
    """The lag's 9 states measured a prepare of 44.7k instructions against 26.2k at 6 and a
    feedback's uncharged part of 68.6k against 37.1k (N = 5): the models follow those ratios.
    The relinearization's charge keeps 59 units (ceil(40 x 38.0 / 26.2)): 59 x 900
    instructions still cover the measured prepare."""
    assert work_budget.prepare_instructions(5, 9) == pytest.approx(
        work_budget.prepare_instructions(5, 6) * 44.7 / 26.2, rel=1e-3)
    assert work_budget.feedback_fixed_instructions(5, 9) == pytest.approx(
        work_budget.feedback_fixed_instructions(5, 6) * 68.6 / 37.1, rel=1e-3)
    assert work_budget.linearization_work(5, 9) == 59
    assert 59 * work_budget.INSTRUCTIONS_PER_UNIT >= 44_700
    assert work_budget.auto_work(5, 9) > work_budget.linearization_work(5, 9)


def test_design_prints_the_budget_and_its_envelope(tmp_path):
    table_1(tmp_path, 10)
    path = tmp_path / "table1_10.toml"
    done = subprocess.run([sys.executable, "-m", "attitude_nmpc.cli", "design", str(path)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    envelope = work_budget.envelope(load_config(path))
    assert f"work budget: {envelope.max_work} units (auto)" in done.stdout
    assert f"at most {envelope.instructions:,} Cortex-M4F instructions" in done.stdout
    done = subprocess.run([sys.executable, "-m", "attitude_nmpc.cli", "design", str(path),
                           "--json"], capture_output=True, text=True)
    data = json.loads(done.stdout)["work_budget"]
    assert (data["max_work"], data["envelope_instructions"]) == (envelope.max_work,
                                                                  envelope.instructions)
    (tmp_path / "none.toml").write_text(TABLE_1 + '\n[rti]\nmax_work = "none"\n')
    done = subprocess.run([sys.executable, "-m", "attitude_nmpc.cli", "design",
                           str(tmp_path / "none.toml")], capture_output=True, text=True)
    assert done.returncode == 0 and "warning" in done.stderr and "no work budget" in done.stderr


@pytest.mark.slow
def test_python_rti_keeps_the_auto_budget_at_n_10(tmp_path):
    """The first 760 steps of `steps` at N = 10 without an [rti] table (through the jumps
    across 95 % of the angle range at 4 to 7 s): no step charges more than the auto budget of
    N = 10, and some come within a QP's setup of it (the budget binds)."""
    config = table_1(tmp_path, 10)
    budget = work_budget.max_work(config)
    trajectory = run_closed_loop(config, PythonRtiController(config), steps_scenario(config),
                                 steps=760, progress=False)
    work = np.asarray(trajectory.details["work"])
    assert work.max() <= budget
    assert np.count_nonzero(work > budget - qp.work_charges(30, 6).qp) >= 1
