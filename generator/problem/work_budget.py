"""The step's work budget ([rti] max_work, docs/method.md §8.11): the charge of a
relinearization, the budget that `max_work = "auto"` chooses, and the instruction envelope a
budget implies on the Cortex-M4F.

The QP's own charges follow its size in qp.work_charges (c_runtime/qp/qcqp.c). The rest of a
step is not charged, because it is the same on every step: the prepare and the fixed part of
the feedback (the gradient and row bounds, the plan's check, the candidate's cost). Their
instruction counts, and the instructions per charged unit, are the measured models below
(Cortex-M4F, float, -O2, `attitude-nmpc target-report` on the paper's vehicle at N = 5, 10
and 20 with a state of NX = 6); for another state dimension they are scaled linearly through
the one other measured state: the lag's 9 states (examples/crazyflie.toml at N = 5), whose
slowest prepare is 44.7k instructions against 26.2k and whose feedback's uncharged part is
68.6k against 37.1k.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from attitude_nmpc.config import WORK_AUTO, WORK_NONE, Config, ConfigError
from attitude_nmpc.reference import qp
from attitude_nmpc.problem.model import NU, NX, state_size
from attitude_nmpc.problem.subproblem import ROWS_PER_STAGE

REFERENCE_NX = 6  # the state dimension the instruction models were measured at

# The charge of a relinearization at the paper's horizon (N = 5), scaled with the prepare's
# instructions: the linearization and condensing, the gradient and row bounds, the check.
WORK_LINEARIZATION = 40
REFERENCE_HORIZON = 5

# The auto budget covers one QP at a multiplier lam > 0 warm-started with half the rows
# (2N constraints) and AUTO_ITERATIONS active-set iterations, in the charges of the QP's size:
# 16 + 6 + 10 x 2 + 8 x 6 = 90 at N = 5, the budget examples/paper.toml takes.
AUTO_ITERATIONS = 8

# Instruction models (Cortex-M4F, float, -O2; measured with target-report): fits through the
# measured values plus a margin, 3 % on the prepare and 10 % on the feedback, that covers
# another vehicle's (issue 28's 1 kg quad at N = 10: prepare 62.6k, feedback 135.1k).
# prepare: its slowest step, 26.2k / 61.8k / 165.5k at N = 5 / 10 / 20.
PREPARE_INSTRUCTIONS = (1_650, 3_980, 225)  # c0 + c1 N + c2 N^2
# The feedback's part not charged on the budget: the smallest F(N) with every measured
# step's feedback <= F + INSTRUCTIONS_PER_UNIT x its work (37.2k / 123.6k / 808.9k at N = 5 /
# 10 / 20 on the 4,500 steps of paper, steps and jumps each). Beyond the gradient, the rows
# and the checks, it takes up what the charges miss at the larger sizes: the relaxed QPs have
# twice the rows of the hard one, which the charges (of n alone) do not see.
FEEDBACK_FIXED_INSTRUCTIONS = (27_000, 0, 24, 107)  # c0 + c2 N^2 + c3 N^3
INSTRUCTIONS_PER_UNIT = 900


@dataclass(frozen=True)
class Envelope:
    """The work budget of a configuration and the instructions of its slowest step."""

    setting: str  # "auto", "none" or "explicit"
    max_work: int  # work units per step (qp.UNLIMITED_WORK for "none")
    work_linearization: int  # the charge of a relinearization
    charges: qp.WorkCharges  # the QP's charges at the subproblem's size
    prepare: int  # instructions of <name>_prepare at most
    feedback_fixed: int  # instructions of the feedback's uncharged part at most
    instructions_per_unit: int
    instructions: int | None  # the slowest step at most; None without a budget

    def summary(self) -> str:
        if self.instructions is None:
            return ("work budget: none (max_work = \"none\"): the slowest step is bounded only "
                    "by the count limits")
        return (f"work budget: {self.max_work} units ({self.setting}), the slowest step at "
                f"most {self.instructions:,} Cortex-M4F instructions (float, -O2): prepare "
                f"{self.prepare:,} + feedback {self.feedback_fixed:,} + "
                f"{self.instructions_per_unit} x {self.max_work} (docs/method.md §8.11)")


# The instructions at 9 states over those at 6 (target-report at N = 5, the slowest step of
# examples/crazyflie.toml against examples/paper.toml, on the 4,500 steps of paper, steps
# and jumps): the prepare 44.7k / 26.2k, the feedback's uncharged part 68.6k / 37.1k (the
# lag's condensing in the applied torques and the QP's change of variables, docs/method.md
# §12.4).
LAG_PREPARE_RATIO = 44.7 / 26.2
LAG_FEEDBACK_RATIO = 68.6 / 37.1
# The relinearization's charge keeps the state scaling it was set with (38.0k / 26.2k: 59
# units at N = 5 and 9 states): 59 x INSTRUCTIONS_PER_UNIT = 53.1k instructions covers the
# measured prepare of 44.7k, so the envelope holds with it (a smaller one would give the
# relaxed QPs more of the budget, and the slowest step more work).
LAG_CHARGE_RATIO = 38.0 / 26.2
LAG_NX = 9


def _state_scale(nx: int, lag_ratio: float) -> float:
    """The factor of an instruction model from REFERENCE_NX to nx states (linear in nx,
    lag_ratio at LAG_NX)."""
    return 1.0 + (nx - REFERENCE_NX) * (lag_ratio - 1.0) / (LAG_NX - REFERENCE_NX)


def _polynomial(coefficients, horizon: int) -> float:
    return sum(c * horizon ** k for k, c in enumerate(coefficients))


def prepare_instructions(horizon: int, nx: int = NX) -> int:
    """The slowest <name>_prepare at this horizon (the model of the measured counts)."""
    return math.ceil(_polynomial(PREPARE_INSTRUCTIONS, horizon)
                     * _state_scale(nx, LAG_PREPARE_RATIO))


def feedback_fixed_instructions(horizon: int, nx: int = NX) -> int:
    """The feedback's uncharged part at this horizon (the measured envelope's intercept)."""
    return math.ceil(_polynomial(FEEDBACK_FIXED_INSTRUCTIONS, horizon)
                     * _state_scale(nx, LAG_FEEDBACK_RATIO))


def linearization_work(horizon: int, nx: int = NX) -> int:
    """The charge of a relinearization (C: <NAME>_WORK_LINEARIZATION): WORK_LINEARIZATION at
    N = 5 and NX = 6, scaled as the prepare's instructions in the horizon and by
    LAG_CHARGE_RATIO in the states, rounded up."""
    ratio = (_polynomial(PREPARE_INSTRUCTIONS, horizon)
             / _polynomial(PREPARE_INSTRUCTIONS, REFERENCE_HORIZON)
             * _state_scale(nx, LAG_CHARGE_RATIO))
    return max(WORK_LINEARIZATION, math.ceil(WORK_LINEARIZATION * ratio - 1e-9))


def subproblem_charges(horizon: int, nx: int = NX) -> qp.WorkCharges:
    """The QP's charges at the hard subproblem's size: n = NU N torques, p = nx rows."""
    return qp.work_charges(NU * horizon, nx)


def auto_work(horizon: int, nx: int = NX) -> int:
    """The budget of max_work = "auto": one QP at lam > 0 warm-started with half the rows and
    AUTO_ITERATIONS iterations, in the charges of the subproblem's size."""
    c = subproblem_charges(horizon, nx)
    half_rows = ROWS_PER_STAGE * horizon // 2
    return c.qp + c.hessian + half_rows * c.warm_start + AUTO_ITERATIONS * c.iteration


def state_dimension(config: Config) -> int:
    """The controller's prediction state dimension, also the rows of the terminal ellipsoid's
    factor: 6, or 9 with an [actuator] table (problem/model.py state_size)."""
    return state_size(config)


def max_work(config: Config) -> int:
    """The step's work budget in units: the explicit number, the auto budget, or
    qp.UNLIMITED_WORK for "none". An explicit number must cover a relinearization: a step
    whose set point changed while its QP was stopped linearizes from the new state before
    anything else (ConfigError otherwise)."""
    setting = config.rti.max_work
    horizon, nx = config.controller.horizon_steps, state_dimension(config)
    if setting == WORK_AUTO:
        return auto_work(horizon, nx)
    if setting == WORK_NONE:
        return qp.UNLIMITED_WORK
    needed = linearization_work(horizon, nx)
    if int(setting) < needed:
        raise ConfigError("rti.max_work", setting,
                          f"does not cover a relinearization ({needed} units at N = {horizon} "
                          f"with {nx} states): give at least {needed}, or \"auto\"",
                          config.source)
    return int(setting)


def envelope(config: Config) -> Envelope:
    """The budget `max_work` resolves to and the instructions of the slowest step it implies
    (a measured envelope, not a proof: docs/method.md §8.11)."""
    horizon, nx = config.controller.horizon_steps, state_dimension(config)
    setting = config.rti.max_work
    budget = max_work(config)
    prepare = prepare_instructions(horizon, nx)
    fixed = feedback_fixed_instructions(horizon, nx)
    bounded = setting != WORK_NONE
    return Envelope(
        setting=setting if isinstance(setting, str) else "explicit", max_work=budget,
        work_linearization=linearization_work(horizon, nx),
        charges=subproblem_charges(horizon, nx),
        prepare=prepare, feedback_fixed=fixed, instructions_per_unit=INSTRUCTIONS_PER_UNIT,
        instructions=prepare + fixed + INSTRUCTIONS_PER_UNIT * budget if bounded else None)


def warning(config: Config) -> str | None:
    """The warning for a configuration without a work budget (max_work = "none")."""
    if config.rti.max_work != WORK_NONE:
        return None
    return ("[rti] max_work = \"none\": no work budget, the slowest step is bounded only by "
            "the count limits (max_linearizations, qp_max_iterations, multiplier_steps) and "
            "may not fit the sample time (docs/method.md §8.11)")
