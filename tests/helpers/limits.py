"""The outcome issue 11 asks of a closed loop through infeasible set-point jumps."""
import numpy as np

from attitude_nmpc import statuses
from attitude_nmpc.simulation.metrics import constraint_ratios

STATE_LIMIT_TOLERANCE = 1e-6  # relative, as issue 11 states it


def assert_limits_kept_without_the_law(trajectory, config) -> None:
    """Finite torques within their bounds, no step on the fallback law (rung 3), and no
    sample beyond the angle or rate limits."""
    assert np.all(np.isfinite(trajectory.u))
    assert np.count_nonzero(trajectory.status == statuses.FALLBACK_LAW) == 0
    ratios = constraint_ratios(trajectory, config)
    for key in ("phi", "theta", "omega_x", "omega_y"):
        assert ratios[key].max() <= 1.0 + STATE_LIMIT_TOLERANCE, key
    assert np.all(np.abs(trajectory.u) <= np.asarray(config.constraints.torque_max))
