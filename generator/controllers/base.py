"""What every closed-loop controller (python-ipopt, python-rti, c-rti, ...) provides."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class StepResult:
    u: np.ndarray  # torque applied from now until the next sample, N m (3)
    status: int  # see statuses.py
    eps: float  # terminal set radius used, (33)
    solve_us: float  # wall time of the controller call, microseconds
    solves: int = 0  # problems the step's solver solved: QP subproblems (RTI), NLPs (Ipopt)
    details: dict = field(default_factory=dict)  # controller-specific intermediates
    # A controller that runs inside the firmware's 1 kHz loop (pid) returns the motor_plant.Drive
    # that sets the motors over the sample; u is then replaced by the drive's
    # commanded_torque(), the mean torque it commanded over the sample. None: u is held.
    drive: object | None = None


class InputRefused(ValueError):
    """The controller refused its input (a generated C controller's negative status)."""


class Controller(Protocol):
    name: str

    def reset(self) -> None:
        """Forget the previous plan (start of a new closed loop)."""

    def step(self, x: np.ndarray, eta_d: np.ndarray) -> StepResult:
        """One sample: x = [eta, eta_dot] measured now, eta_d the set point."""
