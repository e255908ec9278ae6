"""The least-violation subproblem (STATE_SOFT, docs/method.md §8.10) in closed loop on
`crazyflie.toml`'s `jumps` with its one-sample delay, where the linearized state rows are often
out of reach: warm-started where the failed relaxed search stopped, and its plan replaced by
the one the subproblem was linearized along when only that one keeps the state limits in the
nonlinear rollout. C and python-rti in lockstep, and the generated C on the whole run."""
import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.problem.subproblem import STATE_SOFT
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import jumps
from attitude_nmpc.verify import lockstep_rti as lockstep

from helpers.limits import assert_limits_kept_without_the_law
from helpers.paths import CRAZYFLIE_TOML
from helpers.rti_steps import ObservedPair

pytestmark = pytest.mark.slow  # C builds and closed loops of hundreds of steps

DELAYED = PlantOptions(input_delay=True)  # the plant crazyflie.toml's input_delay_steps is for


@pytest.fixture(scope="module")
def config():
    return load_config(CRAZYFLIE_TOML)


def _least_violation_steps(python: PythonRtiController):
    """(a STATE_SOFT plan was solved, the plan it was linearized along was kept instead)."""
    trace = python.last_trace
    soft = [s for s in trace.subproblems if s.level == STATE_SOFT and s.check is not None]
    if not soft:
        return False, False
    z = np.clip(soft[-1].result.z[:-1], -1.0, 1.0).reshape(-1, 3) * python.u_max
    return True, not np.array_equal(python.plan, z)


def test_lockstep_covers_the_least_violation_steps(config, build_root):
    """The whole run holds five STATE_SOFT steps (measured: 378, warm-started, 2 iterations
    where the cold start took 54 and ran out of the budget; 705, 805, 1159 and 1404, whose
    plans' rollouts leave the limits, so the plans they were linearized along are kept): C
    and python take the same statuses and iterates, and the same torques on those steps."""
    pair = lockstep.LockstepPair(config, build_root)
    seen = []
    observed = ObservedPair(pair, lambda p: seen.append(_least_violation_steps(p.python)))
    run_closed_loop(config, observed, jumps(config), None, DELAYED, progress=False)
    report = pair.report()
    assert report.status_mismatches == 0
    assert report.first_iterate_difference is None
    solved = [k for k, (soft, _) in enumerate(seen) if soft]
    kept = [k for k, (_, kept) in enumerate(seen) if kept]
    assert len(solved) >= 3 and len(kept) >= 2, (solved, kept)
    # Measured at most 8.3e-12 on them.
    assert max(report.comparisons[k].du_ratio for k in solved) <= lockstep.DOUBLE_TOLERANCE
    # Elsewhere relaxed QPs at the multiplier's cap, riding the limits, amplify rounding
    # (measured 1.4e-8 at step 622, an 18-iteration TERMINAL_SOFT solve, 2 steps beyond
    # 1e-9; 2.8e-8 there with the code before this warm start): the same iterates, the
    # torques within 1e-6.
    assert report.max_du_ratio <= 1e-6, report.summary()


def test_crazyflie_jumps_keep_the_state_limits_with_the_delay(config, build_root):
    """Issue 11's jump scenario on the Crazyflie with its delay, the true plant of its
    configuration: no sample beyond the angle or rate limits (relative 1e-6), no step on
    the fallback law, torques within bounds. Before this warm start and rule: 5 samples
    beyond the roll limit (up to 9.9 %), 3 beyond the rate limit (up to 24.7 %), and 2 steps
    of the law, after least-violation solves that ran out of the budget."""
    trajectory = run_closed_loop(config, CRtiController(config, build_root=build_root),
                                 jumps(config), None, DELAYED, progress=False)
    assert_limits_kept_without_the_law(trajectory, config)
