"""The least-violation subproblem (STATE_SOFT, docs/method.md §8.10) in closed loop on
`crazyflie.toml`'s `jumps` with its one-sample delay, where the linearized state rows are often
out of reach: warm-started where the failed relaxed search stopped, and its plan replaced by
the one the subproblem was linearized along when only that one keeps the state limits in the
nonlinear rollout. C and python-rti in lockstep, and the generated C on the whole run."""
import dataclasses

import numpy as np
import pytest

from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.problem.subproblem import STATE_SOFT
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.metrics import constraint_ratios
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import jumps
from attitude_nmpc.verify import lockstep_rti as lockstep

from helpers.limits import STATE_LIMIT_TOLERANCE, assert_limits_kept_without_the_law
from helpers.crazyflie import without_lag
from helpers.rti_steps import ObservedPair, hessian_condition, riding_the_limits

pytestmark = pytest.mark.slow  # C builds and closed loops of hundreds of steps

DELAYED = PlantOptions(input_delay=True)  # the plant crazyflie.toml's input_delay_steps is for


@pytest.fixture(scope="module")
def config():
    """crazyflie.toml without its lag: the STATE_SOFT steps below were found on it."""
    return without_lag()


def _least_violation_steps(python: PythonRtiController):
    """(a STATE_SOFT plan was solved, the plan it was linearized along was kept instead)."""
    trace = python.last_trace
    soft = [s for s in trace.subproblems if s.level == STATE_SOFT and s.check is not None]
    if not soft:
        return False, False
    z = np.clip(soft[-1].result.z[:-1], -1.0, 1.0).reshape(-1, 3) * python.u_max
    return True, not np.array_equal(python.plan, z)


@pytest.mark.parametrize("decay, kept_at_least, kept_at_most", [(0.3, 0, 0), (1.0, 1, 5)])
def test_lockstep_covers_the_least_violation_steps(config, build_root, decay, kept_at_least,
                                                   kept_at_most):
    """The whole run holds several STATE_SOFT steps (measured with both decays: 64, 156, 258,
    358, 454, 557, 954, 1054, 1257, 1358 and 1455, with the yaw set points as headings; 64,
    177, 705, 805, 1159, 1160 and 1404 when the controller turned 3-6 rad): C and python
    take the same statuses and iterates, and the same torques on those steps. With the slack's weight shrinking from stage to stage (decay 0.3) every one of
    those plans keeps the limits in its nonlinear rollout; with the same weight at every stage
    (decay 1) some of them leave them (measured: 954), so the plans they were linearized along
    are kept instead, in C as in python."""
    config = dataclasses.replace(riding_the_limits(config), rti=dataclasses.replace(
        riding_the_limits(config).rti, state_slack_decay=decay))
    pair = lockstep.LockstepPair(config, build_root)
    seen, conditions = [], []

    def observe(p):
        seen.append(_least_violation_steps(p.python))
        conditions.append(max(hessian_condition(s) for s in p.python.last_trace.subproblems
                              if s.result is not None))

    observed = ObservedPair(pair, observe)
    run_closed_loop(config, observed, jumps(config), None, DELAYED, progress=False)
    report = pair.report()
    assert report.status_mismatches == 0
    solved = [k for k, (soft, _) in enumerate(seen) if soft]
    kept = [k for k, (_, kept) in enumerate(seen) if kept]
    assert len(solved) >= 3 and kept_at_least <= len(kept) <= kept_at_most, (solved, kept)
    differing = [c.step for c in report.comparisons if c.iterate_difference is not None]
    assert not set(differing) & set(solved), (differing, solved)  # the same iterates there
    # A row of stage k carries the slack with weight decay^(k-1), so its multiplier, and the
    # rounding the QP amplifies with it, is up to 1 / decay^(N-1) (123 at 0.3) times larger.
    # And as on the jump profile of test_c_rti_lockstep.py, a backward-stable solve passes the
    # rounding of the two condensings on as about cond * eps of the step's QP Hessian, which
    # reaches 1.1e8 on these steps (10 x P): measured at most 5e-9 u_max (step 64).
    weights = config.rti.state_slack_decay ** np.arange(config.controller.horizon_steps)
    for k in solved:
        bound = max(lockstep.DOUBLE_TOLERANCE / weights.min(),
                    conditions[k] * np.finfo(float).eps)
        assert report.comparisons[k].du_ratio <= bound, (k, report.comparisons[k].du_ratio)
    # Elsewhere, in stretches where the plans ride the limits with the ellipsoid's multiplier
    # at its cap, the rounding grows from step to step through the warm starts (measured with
    # decay 0.3: 2.6e-9 u_max at step 190, 5.3e-5 at 204, 2.6e-3 at 899, then back below
    # 1e-9): the same statuses, and iterates that differ by more than rounding on 14 (decay
    # 0.3) and 13 (decay 1) of the 1500 steps, none of them a least-violation step; torques
    # within 1e-6 u_max on 98.1 % and 98.3 % of the steps.
    assert len(differing) <= 30, differing
    assert report.max_du_ratio <= 1e-2, report.summary()
    assert np.mean([c.du_ratio <= 1e-6 for c in report.comparisons]) >= 0.97



def test_crazyflie_jumps_keep_the_state_limits_with_the_delay(config, build_root):
    """Issue 11's jump scenario on the Crazyflie with its delay, the true plant of its
    configuration: no sample beyond the angle or rate limits (relative 1e-6), no step on
    the fallback law, torques within bounds. Before this warm start and rule: 5 samples
    beyond the roll limit (up to 9.9 %), 3 beyond the rate limit (up to 24.7 %), and 2 steps
    of the law, after least-violation solves that ran out of the budget."""
    trajectory = run_closed_loop(config, CRtiController(config, build_root=build_root),
                                 jumps(config), None, DELAYED, progress=False)
    assert_limits_kept_without_the_law(trajectory, config)


NOT_POSITIVE_DEFINITE = 3  # qp_status (c_runtime/qp/qp.h): the Hessian of a plan with a NaN


def _beyond_the_limits(trajectory, config) -> tuple[int, float]:
    """Samples beyond the angle or rate limits (relative 1e-6), and the worst ratio."""
    ratios = constraint_ratios(trajectory, config)
    keys = ("phi", "theta", "omega_x", "omega_y")
    return (sum(int(np.count_nonzero(ratios[k] > 1.0 + STATE_LIMIT_TOLERANCE)) for k in keys),
            max(float(ratios[k].max()) for k in keys))


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("inertia_scale", [0.9, 1.1])
def test_crazyflie_jumps_with_a_wrong_inertia(config, build_root, precision, inertia_scale):
    """The jump scenario on the Crazyflie with its delay and the inertia 10 % off, with the
    plans riding the limits (riding_the_limits): the plant leaves them and the state rows
    become infeasible.

    With the default state_slack_decay = 1 the least-violation plans spend the violation they
    cannot avoid at stage 1 on every later stage (for the yaw error); measured (samples
    beyond a limit, of 6000; worst ratio), double / float: x0.9 160, 1.24 / 174, 1.34;
    x1.1 268, 1.95 / 117, 1.31 (847, 2.97 / 901, 2.67 and 494, 1.99 / 671, 2.94 when the
    controller took the yaw set points literally, 3-6 rad, not as headings). The torques
    stay finite and within bounds (issue 11's figure for a 10 % mismatch). In float, before the Givens norm of c_runtime/qp/linalg.h, a
    rotation of two underflowed entries divided 0 by 0 there: the plan became NaN at step 123
    (x0.9) or 449 (x1.1), every later QP failed on its Hessian, and the torque was 0 to the
    end of the run.

    With state_slack_decay = 0.3 the violation must shrink along the horizon: x0.9 137, 1.15
    / 135, 1.16; x1.1 42, 1.02 / 88, 1.21 (docs/method.md §8.10, which also measures what it
    costs under an unmodelled actuator lag)."""
    plant = PlantOptions(input_delay=True, inertia_mismatch=(inertia_scale,) * 3)
    config = riding_the_limits(config)
    decayed = dataclasses.replace(config, rti=dataclasses.replace(config.rti,
                                                                  state_slack_decay=0.3))
    worst = {}
    for run_config in (config, decayed):
        controller = CRtiController(run_config, precision=precision, build_root=build_root)
        trajectory = run_closed_loop(run_config, controller, jumps(run_config), None, plant,
                                     progress=False)
        assert np.all(np.isfinite(trajectory.u))
        assert np.all(np.abs(trajectory.u) <= np.asarray(config.constraints.torque_max))
        assert np.all(np.isfinite(trajectory.details["state_slack"]))
        assert not np.any(trajectory.details["qp_status"] == NOT_POSITIVE_DEFINITE)
        first_jump = int(np.argmax(np.any(trajectory.eta_d != 0.0, axis=1)))
        assert not np.any(np.all(trajectory.u_command[first_jump:] == 0.0, axis=1))
        beyond, worst[run_config.rti.state_slack_decay] = _beyond_the_limits(trajectory,
                                                                            run_config)
    assert worst[1.0] > 1.2  # the plant did leave the limits
    assert worst[0.3] < worst[1.0]  # less with the decay
    assert beyond <= 300 and worst[0.3] <= 1.25, (beyond, worst)


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("inertia_scale", [0.9, 1.1])
def test_crazyflie_jumps_with_a_wrong_inertia_at_the_defaults(config, build_root, precision,
                                                               inertia_scale):
    """The same run with the configuration as it is (state_backoff 4 %, max_work 90): the
    rows' margin absorbs most of the model error. Measured (samples beyond a limit of 6000,
    worst ratio), double / float: x0.9 85, 1.069 / 83, 1.063; x1.1 6, 1.010 / 3, 1.007
    (with the former 1 % and no work budget: 160, 1.24 / 174, 1.34 and 268, 1.95 / 117,
    1.31). Torques finite and within bounds; the only steps of zero torque are the first two
    after the first jump, whose QP from rest ran out of the step's work (the plan applied is
    the rest plan; the next sample resumes the QP)."""
    plant = PlantOptions(input_delay=True, inertia_mismatch=(inertia_scale,) * 3)
    controller = CRtiController(config, precision=precision, build_root=build_root)
    trajectory = run_closed_loop(config, controller, jumps(config), None, plant, progress=False)
    assert np.all(np.isfinite(trajectory.u))
    assert np.all(np.abs(trajectory.u) <= np.asarray(config.constraints.torque_max))
    assert not np.any(trajectory.details["qp_status"] == NOT_POSITIVE_DEFINITE)
    assert np.all(trajectory.details["work"] <= config.rti.max_work)
    first_jump = int(np.argmax(np.any(trajectory.eta_d != 0.0, axis=1)))
    zero = np.all(trajectory.u_command[first_jump:] == 0.0, axis=1)
    assert not np.any(zero[2:])
    beyond, worst = _beyond_the_limits(trajectory, config)
    assert beyond <= 120 and worst <= 1.1, (beyond, worst)
