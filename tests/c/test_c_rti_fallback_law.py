"""Rung 3's fallback law (docs/method.md §9) and the budget exits before it (§8.11) in closed
loop: the C and python-rti in lockstep with step budgets small enough that steps end with no
subproblem solved and the law runs on many of them, and the generated C on
`jumps` with a 10 % inertia mismatch, where rung 3 used to diverge (the saturated CTC law took
the tilt to 40 deg)."""
import dataclasses

import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.design.procedure import design as run_design
from attitude_nmpc.reference.fallback_law import FallbackLaw, in_viable_set
from attitude_nmpc.problem.model import build_model
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import jumps
from attitude_nmpc.verify import lockstep_rti as lockstep

from helpers.paths import PAPER_TOML
from helpers.rti_steps import ObservedPair, solved_nothing

pytestmark = pytest.mark.slow  # C builds and closed loops of hundreds of steps


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


def _tight_budget(config, iterations=4):
    """A step budget of few active-set iterations: on `jumps` many steps solve no subproblem
    (the next sample continues), and with 4 the last plan, continued, often leaves the
    limits on some of them: rung 3."""
    return dataclasses.replace(config, rti=dataclasses.replace(config.rti,
                                                               qp_max_iterations=iterations))


@pytest.mark.parametrize("scale, iterations", [(1.0, 12), (0.9, 4)])
def test_lockstep_covers_the_budget_exits_and_the_fallback_law(config, build_root, scale,
                                                               iterations):
    """Few active-set iterations per step leave `jumps` steps without a solved subproblem:
    the continuation (the last plan applied while it keeps the limits, the stopped working
    set kept for the next sample) and, with the mismatch and 4 iterations, the law run in
    closed loop in both, from states the plans drove near the limits (and beyond them), with
    identical statuses, iterates and torques."""
    tight = _tight_budget(config, iterations)
    pair = lockstep.LockstepPair(tight, build_root)
    exits = []
    observed = ObservedPair(pair, lambda p: exits.append(solved_nothing(p.python.last_trace)))
    run_closed_loop(tight, observed, jumps(tight), 400,
                    PlantOptions(inertia_mismatch=(scale,) * 3), progress=False)
    report = pair.report()
    assert report.status_mismatches == 0
    assert report.first_iterate_difference is None  # same iterations, multipliers, statuses
    law_steps = [c for c in report.comparisons if c.c_status == statuses.FALLBACK_LAW]
    if scale == 1.0:
        # measured: 16 budget exits, none on the law; the whole loop as the lockstep of
        # `jumps` (measured 1.6e-10). With the mismatch the plans between the law's steps
        # ride the limits from states beyond them, where the QPs amplify rounding further
        # (measured 1.9e-9 on an uncertified plan's step): only the law's steps are bounded
        # there.
        assert sum(exits) >= 10 and not law_steps
        assert report.max_du_ratio <= lockstep.DOUBLE_TOLERANCE, report.summary()
    else:
        assert len(law_steps) >= 100  # measured: 298 budget exits, 125 on the law, of 400
    # The law is a few dozen operations on the same state: rounding only (measured 6e-16).
    assert all(c.du_ratio <= 1e-12 for c in law_steps)


def _ratios(config, trajectory):
    """Per sample: max(|phi|, |theta|) / angle_max and max(|omega_x|, |omega_y|) / rate_max."""
    angle = np.abs(trajectory.eta[:, :2]).max(axis=1) / config.constraints.angle_max
    rate = np.abs(trajectory.omega[:, :2]).max(axis=1) / config.constraints.rate_max
    return angle, rate


@pytest.mark.parametrize("budget", ["default", "tight"])
@pytest.mark.parametrize("scale", [0.9, 1.1])
def test_the_fallback_law_on_jumps_with_an_inertia_mismatch(config, build_root, scale, budget):
    """With the default budget rung 3 is rare here (measured none at scale 0.9, 6 before the
    warm-started least-violation subproblem of docs/method.md §8.10, none at 1.1); the tight
    budget makes it run on many steps (465 and 420). From a state inside
    its viable set the law keeps the limits. From one beyond it (the plans leave states that
    no torque stops within the limits) the law brakes: the next angle is within the limit or
    at most the entry's stopping point under the emergency braking a_e (slowed by the heavier
    plant, scale > 1), and the body rate grows beyond the limit by at most the mismatch's
    share of the largest one-sample change, |1/scale - 1| a_e delta."""
    if budget == "tight":
        config = _tight_budget(config)
    design = run_design(config)
    law, model = FallbackLaw.from_design(config, design), build_model(config, design)
    trajectory = run_closed_loop(config, CRtiController(config, build_root=build_root),
                                 jumps(config), None,
                                 PlantOptions(inertia_mismatch=(scale,) * 3), progress=False)
    assert np.all(np.isfinite(trajectory.u))
    assert np.all(np.abs(trajectory.u) <= law.u_max)
    angle, rate = _ratios(config, trajectory)
    steps = np.nonzero(trajectory.status[:-1] == statuses.FALLBACK_LAW)[0]
    if budget == "tight":
        assert len(steps) >= 200, len(steps)
    braking = np.array(law.emergency) / max(scale, 1.0)
    rate_slack = abs(1.0 / scale - 1.0) * max(law.emergency) * law.delta
    for k in steps:
        eta, eta_dot = trajectory.eta[k, :2], trajectory.eta_dot[k, :2]
        if in_viable_set(law, model, np.r_[trajectory.eta[k], trajectory.eta_dot[k]]):
            # Inside the viable set the next sample keeps the limits (tightened to 0.98 on
            # the model; measured at most 0.983 with the mismatch).
            assert angle[k + 1] <= 1.0 and rate[k + 1] <= 1.0, k
            continue
        stops = np.abs(eta + eta_dot * np.abs(eta_dot) / (2.0 * braking))
        angle_bound = max(stops.max() / config.constraints.angle_max, angle[k], 1.0)
        assert angle[k + 1] <= angle_bound, k
        assert rate[k + 1] <= max(rate[k], 1.0) + rate_slack / config.constraints.rate_max, k
