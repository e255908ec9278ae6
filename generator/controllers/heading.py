"""The set point's yaw as a heading: every controller turns the short way.

Yaw has no limit and the model does not depend on it, so psi_d and psi_d + 2 pi k are the
same attitude; a controller given psi_d = 3 rad while at -3 rad would otherwise turn 6 rad
instead of 0.28. The set point's yaw is moved by whole turns to within pi of the measured yaw
(C: nearest_heading in c_runtime/common/nmpc_controller.h, the same operations, so python-rti
and the C agree bit for bit). A set point within pi already is kept bit for bit.
"""
from __future__ import annotations

import math

import numpy as np

# Beyond this many radians of the measured yaw the set point is kept (float has no whole
# turns there; the C's bound).
HEADING_RANGE = 1e9


def nearest_heading(psi_d: float, psi: float) -> float:
    """psi_d moved by whole turns to within pi of psi (rad)."""
    d = psi_d - psi
    if -math.pi < d < math.pi or not -HEADING_RANGE < d < HEADING_RANGE:
        return psi_d
    turns = float(int((d + math.copysign(math.pi, d)) / (2.0 * math.pi)))  # rounded
    return psi_d - turns * (2.0 * math.pi)


def toward_heading(eta_d, x) -> np.ndarray:
    """eta_d (a copy) with its yaw the heading nearest the measured yaw x[2]."""
    eta_d = np.array(eta_d, dtype=float)
    eta_d[2] = nearest_heading(float(eta_d[2]), float(x[2]))
    return eta_d
