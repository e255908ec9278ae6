"""One step of the disturbance observer of estimator.py, as the controllers run it (python-rti
and the generated C, c_runtime/rti_disturbance/observer.c, operation for operation).

At sample k, with the measured x_k, the state x_{k-1} measured at the last sample, the torque
u_{k-1} that acted on the vehicle over the last sample (with input_delay_steps = 1 the torque
that was in flight) and the last estimate d_hat_{k-1}:

    x_pred = RK4(x_{k-1}, u_{k-1} + d_hat_{k-1})
    d_hat_k = clamp(d_hat_{k-1} + K_o (eta_dot_k - x_pred[3:6]), -d_max, d_max)

A non-finite estimate (a prediction far outside the model's domain) is reset to zero, and the
step says so (details["disturbance_reset"], <name>_info.disturbance_reset): it never reaches
the torque.
"""
from __future__ import annotations

import numpy as np

from attitude_nmpc.design.estimator import DisturbanceEstimator
from attitude_nmpc.reference.prediction_model import PredictionModel

AXES = 3  # of the torque and of d (problem/model.py NU)


def observe(model: PredictionModel, estimator: DisturbanceEstimator, d_hat: np.ndarray,
            x_previous: np.ndarray, u_acted: np.ndarray,
            x: np.ndarray) -> tuple[np.ndarray, bool]:
    """(d_hat_k, reset): the new estimate, and whether it was reset to zero."""
    x_pred = np.array(model.rk4(x_previous, u_acted + d_hat), dtype=float).ravel()
    error = np.asarray(x, dtype=float)[3:6] - x_pred[3:6]
    updated = d_hat + np.array([sum(estimator.gain[i, j] * error[j] for j in range(AXES))
                                for i in range(AXES)])
    if not np.all(np.isfinite(updated)):
        return np.zeros(AXES), True
    return np.clip(updated, -estimator.bound, estimator.bound), False
