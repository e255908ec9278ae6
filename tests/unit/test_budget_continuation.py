"""The RTI continuation of a step whose budget ran out before any subproblem was solved
(docs/method.md §8.11): python-rti applies the plan the step was linearized along (the last
plan, shifted) while its rollout keeps the state limits, and the next sample's relaxed solve
starts from the working set and multiplier where this one stopped. The C does the same in
lockstep (tests/c/test_c_rti_fallback_law.py)."""
import dataclasses

import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.reference import qp
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.problem.subproblem import KEPT_MULTIPLIER_MAX, TERMINAL_SOFT
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.scenarios import jumps

from helpers.paths import PAPER_TOML
from helpers.rti_steps import solved_nothing

pytestmark = pytest.mark.slow  # 500 closed-loop steps of python-rti: about 2 s

# The first 5 s of `jumps`. Its yaw set points are headings (generator/controllers/heading.py):
# yaw jumps of at most half a turn, where the budget binds less often than over the 3-6 rad
# the controller turned before (the counts below were 55, 64 and 43 then).
STEPS = 500


class Recording(PythonRtiController):
    """python-rti that keeps, per step, its trace, the plan it was linearized along, the
    applied torque and the warm start it leaves to the next step."""

    def reset(self) -> None:
        super().reset()
        self.linearized_plan = None
        self.records = []

    def prepare(self) -> None:
        super().prepare()
        self.linearized_plan = None if self.linearization is None else self.plan.copy()

    def feedback(self, x, eta_d):
        active_before = self.active
        u, trace = super().feedback(x, eta_d)
        self.records.append((trace, self.linearized_plan, u, self.active, self.lam,
                             self.start_level, active_before))
        return u, trace


@pytest.fixture(scope="module")
def tight_run():
    """`jumps` on the nominal plant with 12 active-set iterations per step."""
    config = load_config(PAPER_TOML)
    config = dataclasses.replace(config, rti=dataclasses.replace(config.rti,
                                                                 qp_max_iterations=12))
    controller = Recording(config)
    trajectory = run_closed_loop(config, controller, jumps(config), STEPS, progress=False)
    return config, controller, trajectory


def test_a_step_that_solves_nothing_applies_the_last_plan_and_keeps_its_iterate(tight_run):
    """A search cut short by the budget is continued; one that ended INFEASIBLE is not (its
    multipliers run off along the dual's ray)."""
    config, controller, _ = tight_run
    exits = [r for r in controller.records[1:] if solved_nothing(r[0])]
    assert len(exits) >= 15  # measured: 20 of 500
    u_max = np.array(config.constraints.torque_max)
    cut_short = 0
    for trace, linearized_plan, u, active, lam, start_level, active_before in exits:
        assert trace.status == statuses.FALLBACK_UNCERTIFIED  # the plan kept the limits
        np.testing.assert_array_equal(u, np.clip(linearized_plan[0], -u_max, u_max))
        # The last solve the budget stopped; it may have had no iteration, when the budget
        # ended with the factorization of its QP (measured: step 400).
        stopped = trace.subproblems[-1].failed[-1]
        assert start_level == TERMINAL_SOFT
        if stopped.status == qp.MAX_ITERATIONS:
            cut_short += 1
            multipliers = np.abs(np.concatenate([stopped.qp.y_rows, stopped.qp.y_bounds]))
            # Far below the cut (measured: at most 1.7e4), so no rounding decides it.
            assert multipliers.max() < 1e-3 * KEPT_MULTIPLIER_MAX
            assert active == stopped.qp.active and lam == stopped.lam
        else:
            assert stopped.status == qp.INFEASIBLE
            assert active == active_before  # not continued
    assert cut_short >= len(exits) - 3  # measured: 20 of 20


def test_the_next_sample_continues_from_the_kept_iterate(tight_run):
    """The step after a budget exit warm-starts its first solve from the stopped working set
    and, with a fresh budget, mostly ends the iteration there."""
    _, controller, _ = tight_run
    records = controller.records
    continued = [(records[k][0], records[k + 1][0]) for k in range(1, len(records) - 1)
                 if solved_nothing(records[k][0])]
    solved_next = [after for _, after in continued if not solved_nothing(after)]
    assert len(solved_next) >= len(continued) // 2  # measured: 15 of 20


def test_a_tight_budget_keeps_the_limits_without_the_fallback_law(tight_run):
    """Before the continuation, 12 iterations per step put `jumps` on rung 3 on most steps
    (the same working set was solved again each sample) and took the vehicle beyond the
    angle limit. Now: no rung 3 and both limits kept on the nominal plant."""
    config, _, trajectory = tight_run
    assert not np.any(trajectory.status == statuses.FALLBACK_LAW)
    cons = config.constraints
    assert np.abs(trajectory.eta[:, :2]).max() <= cons.angle_max * (1 + 1e-6)
    assert np.abs(trajectory.omega[:, :2]).max() <= cons.rate_max * (1 + 1e-6)


@pytest.fixture(scope="module")
def default_run():
    """`jumps` on the nominal plant with the default budget ([rti] max_work = 90)."""
    config = load_config(PAPER_TOML)
    controller = Recording(config)
    trajectory = run_closed_loop(config, controller, jumps(config), STEPS, progress=False)
    return config, controller, trajectory


def test_every_step_stays_within_its_work_budget(default_run):
    config, controller, _ = default_run
    work = np.array([r[0].work for r in controller.records])
    assert work.max() <= config.rti.max_work
    # the budget binds: steps end within an iteration's work of it (measured: 38 of 500)
    assert np.count_nonzero(work > config.rti.max_work - qp.WORK_ITERATION) >= 25


def test_a_budget_exit_is_resumed_by_the_next_sample(default_run):
    """A step whose relaxed QP ran out of work hands that QP to the next sample: the same
    linearization, no new factorization (WORK_RESUME), its iterations going on."""
    config, controller, trajectory = default_run
    records = controller.records
    resumed = [k for k in range(1, len(records)) if records[k][0].resumed]
    assert len(resumed) >= 15  # measured: 20 of 500
    for k in resumed:
        before, after = records[k - 1][0], records[k][0]
        assert solved_nothing(before)
        stopped = before.subproblems[-1].failed[-1]
        assert stopped.resumable and before.subproblems[-1].result.work == 0
        first = after.subproblems[0].solves()[0]
        assert first.work >= qp.WORK_RESUME
        if first.multiplier_steps == 0:
            assert first.work == qp.WORK_RESUME + qp.WORK_ITERATION * first.iterations
    # Nominal plant: no step of the fallback law and both limits kept (issue 11).
    assert not np.any(trajectory.status == statuses.FALLBACK_LAW)
    cons = config.constraints
    assert np.abs(trajectory.eta[:, :2]).max() <= cons.angle_max * (1 + 1e-6)
    assert np.abs(trajectory.omega[:, :2]).max() <= cons.rate_max * (1 + 1e-6)
