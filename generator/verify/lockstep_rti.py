"""Lockstep of the generated C controller (c-rti) with its Python specification (python-rti).

double: both controllers receive the same measured state every step of the closed loop
(python-rti's torque drives the plant). The contract: the torques agree within
max(DOUBLE_TOLERANCE, cond eps) * u_max on every step, cond the condition number of the step's
QP Hessians (step_bound), and the statuses are identical. Both run the same
operations in double, in the same order except the summation order of the condensing and
of the QP's dot products (numpy's BLAS against plain loops): rounding differences of a few
1e-16, amplified by the QP's conditioning. Measured on the paper scenario: at most 4e-12
u_max (1e-11 on the Crazyflie's). 1e-9 u_max leaves a wide margin for rounding and none for
a wrong formula, a different active set or a different fallback. Where the QP is worse
conditioned (the relaxed subproblems on the jump profile) a backward-stable solve passes the
rounding differences on as about cond * eps, and the bound follows it. The actuator lag's QP
(cond up to 4e7, docs/method.md §12.4) is formed by python-rti as the C forms it
(controllers/lag_qp.py): the same bits, 0 u_max measured.
The QP iterates (the subproblems' statuses, iteration counts, ellipsoid multipliers and
certificates, the last QP's multipliers, and the working set after the step) are compared
too: the first step where they differ is reported, because it usually explains a later
torque mismatch. With a [disturbance] table the estimates d_hat must agree within
DOUBLE_TOLERANCE * u_max too (they feed the next step's prediction); double_lockstep then
takes the plant's disturbance torque (plant_options) so that the observer has work to do.

float: the float C controller and the double C controller each run their own closed loop
(floating-point differences change the trajectory, so a lockstep on one trajectory would
compare float with a state it never produced). The contract: every axis' RMS tracking error
within FLOAT_RMS_TOLERANCE of double's, and the same constraint record (violation counts per
bound, metrics.py). The float controller rounds at FLT_EPSILON (about 1e-7) and its QP
tolerances are relative to it: without an [actuator] table its torques differ from double's
by about 1e-4 u_max step by step, and the RMS errors by about 5e-5 of themselves
(examples/paper.toml), far below 2 %, unless float changes what the controller does (many
more fallbacks, a different active set that sticks): that is what the bound is there to
catch. With the lag the QP is stiffer (docs/method.md §12.4) and the relaxed plans' cost is
flat along some torques: fed the double closed loop's measurements, float's torques leave
double's by 1e-2 u_max within the first 20 steps of `paper` (examples/crazyflie.toml; the
plans' costs agree to 5e-6), and the RMS errors differ by 0.6 / 1.5 / 0.2 %. So there the
bound sits near what float's rounding does, and nearby tunings cross it (docs/method.md
§13.1). And |u| <= u_max holds exactly in float too (the bounds are rounded
toward zero, codegen_rti.c_literal).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from attitude_nmpc.simulation.closed_loop import Trajectory, run_closed_loop
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.codegen.rti import GenerateError
from attitude_nmpc.config import Config
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.problem.subproblem import STATE_SOFT
from attitude_nmpc.simulation.metrics import compute_metrics
from attitude_nmpc.simulation.scenarios import Scenario, paper

DOUBLE_TOLERANCE = 1e-9  # |u_python - u_c| <= DOUBLE_TOLERANCE * u_max, every axis, every step
FLOAT_RMS_TOLERANCE = 0.02  # |rms_float - rms_double| <= 2 % of rms_double, every axis
VERIFY_PRECISIONS = ("double", "float", "both")
LAM_TOLERANCE = 1e-6  # relative: multipliers that agree to this are "the same iterate"
# The QP's multipliers y (qp.h) of the last accepted subproblem, relative to max |y|: they
# solve the same KKT system, so they agree to rounding times its conditioning.
MULTIPLIER_TOLERANCE = 1e-6


@dataclass
class StepComparison:
    step: int
    du_ratio: float  # max_i |u_python,i - u_c,i| / u_max_i
    python_status: int
    c_status: int
    iterate_difference: str | None  # the first QP iterate that differs, in words
    # max_i |d_hat_python,i - d_hat_c,i| / u_max_i, and the same of the applied torque's
    # estimate with the lag (0 without the tables)
    dd_ratio: float = 0.0
    bound: float = 0.0  # this step's bound on du_ratio (step_bound)


@dataclass
class DoubleLockstepReport:
    steps: int
    max_du_ratio: float
    max_du_step: int
    status_mismatches: int
    first_failure: StepComparison | None  # the first step breaking the contract
    first_iterate_difference: StepComparison | None
    certified_python: int
    certified_c: int
    qp_solves_python: int
    qp_solves_c: int
    max_dd_ratio: float = 0.0  # the largest StepComparison.dd_ratio
    comparisons: list[StepComparison] = field(repr=False, default_factory=list)

    @property
    def passed(self) -> bool:
        return self.first_failure is None

    def _bound_at(self, step: int) -> float:
        bound = self.comparisons[step].bound if step < len(self.comparisons) else 0.0
        return max(bound, DOUBLE_TOLERANCE)

    def summary(self) -> str:
        lines = [f"double lockstep on {self.steps} steps: "
                 f"{'PASSED' if self.passed else 'FAILED'}",
                 f"  max |u_python - u_c| / u_max = {self.max_du_ratio:.3e} at step "
                 f"{self.max_du_step} (bound there {self._bound_at(self.max_du_step):.3g}: "
                 f"max({DOUBLE_TOLERANCE:g}, cond x eps))",
                 f"  max |d_hat_python - d_hat_c| / u_max = {self.max_dd_ratio:.3e}",
                 f"  status mismatches: {self.status_mismatches}",
                 f"  certified steps: python-rti {self.certified_python}, c-rti "
                 f"{self.certified_c} of {self.steps}",
                 f"  QP subproblems: python-rti {self.qp_solves_python}, c-rti {self.qp_solves_c}"]
        first = self.first_iterate_difference
        lines.append("  QP iterates: identical on every step" if first is None else
                     f"  first QP iterate difference at step {first.step}: "
                     f"{first.iterate_difference}")
        if self.first_failure is not None:
            f = self.first_failure
            lines.append(f"  first failing step {f.step}: |du|/u_max = {f.du_ratio:.3e}, status "
                         f"python {f.python_status} / c {f.c_status}"
                         + (f"; iterates: {f.iterate_difference}" if f.iterate_difference else ""))
        return "\n".join(lines)


def step_bound(python: PythonRtiController) -> float:
    """max(DOUBLE_TOLERANCE, cond * eps), cond the largest condition number of the last
    step's QP Hessians H + 2 lam Lq'Lq (python-rti's)."""
    conditions = [float(np.linalg.cond(s.qcqp.H + 2.0 * s.result.lam * s.qcqp.Lq.T @ s.qcqp.Lq))
                  for s in python.last_trace.subproblems]
    return max([DOUBLE_TOLERANCE] + [c * float(np.finfo(float).eps) for c in conditions])


def _close(a: float, b: float, rel: float) -> bool:
    return abs(a - b) <= rel * max(abs(a), abs(b), 1e-300) or (np.isnan(a) and np.isnan(b))


def iterate_difference(python: PythonRtiController, c: CRtiController) -> str | None:
    """The first QP iterate of the last step that differs between the two, or None."""
    trace, ws = python.last_trace, c.internal
    if len(trace.subproblems) != ws.trace_count:
        return f"{len(trace.subproblems)} subproblems in python-rti, {ws.trace_count} in C"
    for j, sub in enumerate(trace.subproblems):
        r = sub.result
        pairs = (("QCQP status", r.status, ws.trace_qp_status[j]),
                 ("active-set iterations", r.iterations, ws.trace_iterations[j]),
                 ("multiplier steps", r.multiplier_steps, ws.trace_multiplier_steps[j]))
        for what, a, b in pairs:
            if a != b:
                return f"subproblem {j}: {what} {a} (python) vs {b} (C)"
        if not _close(r.lam, ws.trace_lam[j], LAM_TOLERANCE):
            return f"subproblem {j}: ellipsoid multiplier {r.lam!r} vs {ws.trace_lam[j]!r}"
        if sub.level != ws.trace_soft[j]:
            return (f"subproblem {j}: relaxation level {sub.level} (python) vs "
                    f"{ws.trace_soft[j]} (C)")
        certified = -1 if sub.check is None else int(sub.check.certified)
        if certified != ws.trace_certified[j]:
            return f"subproblem {j}: certified {certified} (python) vs {ws.trace_certified[j]} (C)"
    last = trace.subproblems[-1] if trace.subproblems else None
    if last is not None and last.check is not None and last.level != STATE_SOFT:
        # a hard or TERMINAL_SOFT subproblem was accepted: C copied its multipliers
        ffi = c.ffi
        y_python = np.concatenate([last.result.qp.y_rows, last.result.qp.y_bounds])
        y_c = np.array(ffi.unpack(ws.y_rows, len(last.result.qp.y_rows))
                       + ffi.unpack(ws.y_bounds, len(last.result.qp.y_bounds)))
        scale = max(float(np.max(np.abs(y_python))), 1e-300)
        worst = float(np.max(np.abs(y_python - y_c))) / scale
        if worst > MULTIPLIER_TOLERANCE:
            return (f"subproblem {len(trace.subproblems) - 1}: QP multipliers differ by "
                    f"{worst:.2e} of max |y|")
    active_c = (tuple(ws.active_constraint[0:ws.active_size]),
                tuple(ws.active_side[0:ws.active_size]))
    if (python.active.constraints, python.active.sides) != active_c:
        return (f"working set after the step {python.active.constraints}/"
                f"{python.active.sides} (python) vs {active_c[0]}/{active_c[1]} (C)")
    return None


class LockstepPair:
    """A Controller (base.py) that steps python-rti and c-rti on the same measured state and
    returns python-rti's result, recording the comparison of each step."""

    name = "python-rti+c-rti"

    def __init__(self, config: Config, build_root=None):
        self.python = PythonRtiController(config)
        self.c = CRtiController(config, "double", build_root=build_root)
        self.u_max = np.array(config.constraints.torque_max, dtype=float)
        self.comparisons: list[StepComparison] = []
        self.qp_solves = [0, 0]

    def reset(self) -> None:
        self.python.reset()
        self.c.reset()
        self.comparisons = []
        self.qp_solves = [0, 0]

    def step(self, x, eta_d) -> StepResult:
        a = self.python.step(x, eta_d)
        b = self.c.step(x, eta_d)
        if self.python.config.controller.input_delay_steps:
            # The torque in flight is an input of a delay-compensated controller, like x: both
            # must predict with the one the plant really gets (python-rti's). Left to its own,
            # the C controller would feed its rounding differences back through the
            # prediction, and they grow by the controller's gain every sample.
            for i, value in enumerate(a.u):
                self.c.internal.previous_u[i] = value
        if self.python.applied_torque is not None:
            # The applied torque's estimate (the lag) is carried from the controllers' own
            # torques: the same feedback of rounding differences, the same cure.
            for i, value in enumerate(self.python.applied_torque):
                self.c.internal.applied_torque[i] = value
        du = float(np.max(np.abs(a.u - b.u) / self.u_max))
        dd = max((float(np.max(np.abs(a.details[key] - b.details[key]) / self.u_max))
                  for key in ("disturbance", "applied_torque") if key in a.details),
                 default=0.0)
        self.comparisons.append(StepComparison(len(self.comparisons), du, a.status, b.status,
                                               iterate_difference(self.python, self.c), dd,
                                               step_bound(self.python)))
        self.qp_solves[0] += a.solves
        self.qp_solves[1] += b.solves
        return a


    def report(self) -> DoubleLockstepReport:
        cs = self.comparisons
        worst = max(cs, key=lambda c: c.du_ratio)
        failing = [c for c in cs
                   if c.du_ratio > max(c.bound, DOUBLE_TOLERANCE)
                   or c.dd_ratio > DOUBLE_TOLERANCE
                   or c.python_status != c.c_status]
        differing = [c for c in cs if c.iterate_difference is not None]
        return DoubleLockstepReport(
            steps=len(cs), max_du_ratio=worst.du_ratio, max_du_step=worst.step,
            status_mismatches=sum(c.python_status != c.c_status for c in cs),
            first_failure=failing[0] if failing else None,
            first_iterate_difference=differing[0] if differing else None,
            certified_python=sum(c.python_status == 0 for c in cs),
            certified_c=sum(c.c_status == 0 for c in cs),
            qp_solves_python=self.qp_solves[0], qp_solves_c=self.qp_solves[1],
            max_dd_ratio=max(c.dd_ratio for c in cs), comparisons=cs)


def modeled_plant(config: Config, disturbance=(0.0, 0.0, 0.0)) -> PlantOptions:
    """The plant the configuration's controller expects: with its input delay, if any, and
    a constant disturbance torque (N m), and with an [actuator] table its lag (the plant's
    lag is one time constant: the mean of the table's)."""
    lag = 0.0 if config.actuator is None else float(np.mean(config.actuator.time_constant))
    return PlantOptions(input_delay=bool(config.controller.input_delay_steps),
                        disturbance=tuple(disturbance), actuator_lag=lag)


def double_lockstep(config: Config, steps: int | None = None, build_root=None,
                    scenario: Scenario | None = None, progress: bool | None = None,
                    disturbance=(0.0, 0.0, 0.0)) -> DoubleLockstepReport:
    """The double lockstep on a scenario (default: `paper`) from the level rest state, with
    a constant disturbance torque on the plant (N m)."""
    scenario = scenario or paper(config, steps)
    pair = LockstepPair(config, build_root)
    run_closed_loop(config, pair, scenario, steps, modeled_plant(config, disturbance),
                    progress=progress)
    return pair.report()


@dataclass
class FloatReport:
    steps: int
    rms_double: list[float]  # deg per axis
    rms_float: list[float]
    violations_double: dict
    violations_float: dict
    certified_double: int
    certified_float: int
    max_torque_ratio_float: float  # max_k,i |u_k,i| / u_max,i of the float loop: <= 1

    @property
    def rms_ratio(self) -> list[float]:
        return [abs(f - d) / d for f, d in zip(self.rms_float, self.rms_double)]

    @property
    def passed(self) -> bool:
        return (all(r <= FLOAT_RMS_TOLERANCE for r in self.rms_ratio)
                and self.violations_double == self.violations_float
                and self.max_torque_ratio_float <= 1.0)

    def summary(self) -> str:
        axes = ("phi", "theta", "psi")
        rows = [f"float closed loop against double on {self.steps} steps: "
                f"{'PASSED' if self.passed else 'FAILED'}"]
        for axis, d, f, r in zip(axes, self.rms_double, self.rms_float, self.rms_ratio):
            rows.append(f"  RMS {axis} error: double {d:.6f} deg, float {f:.6f} deg, "
                        f"difference {100 * r:.4f} % (bound {100 * FLOAT_RMS_TOLERANCE:g} %)")
        same = self.violations_double == self.violations_float
        rows.append(f"  constraint record: {'identical' if same else 'DIFFERENT'} "
                    f"(double {self.violations_double}, float {self.violations_float})")
        rows.append(f"  certified steps: double {self.certified_double}, float "
                    f"{self.certified_float} of {self.steps}")
        rows.append(f"  float torques: max |u_i| / u_max,i = {self.max_torque_ratio_float!r} "
                    f"(bound 1, exactly)")
        return "\n".join(rows)


def closed_loop(config: Config, precision: str, steps: int | None = None, build_root=None,
                progress: bool | None = None) -> Trajectory:
    controller = CRtiController(config, precision, build_root=build_root)
    return run_closed_loop(config, controller, paper(config, steps), steps,
                           modeled_plant(config), progress=progress)


def verify(config: Config, precision: str = "both", steps: int | None = None,
           build_root=None, disturbance=(0.0, 0.0, 0.0)) -> list:
    """The checks of `attitude-nmpc verify` (backends.py) on the `paper` scenario: the double
    lockstep (with a constant disturbance torque on the plant, N m), the float closed loop
    against double, or both."""
    if precision not in VERIFY_PRECISIONS:
        raise GenerateError(f"precision must be one of {', '.join(VERIFY_PRECISIONS)}, "
                            f"got {precision!r}")
    reports = []
    if precision in ("double", "both"):
        reports.append(double_lockstep(config, steps, build_root, disturbance=disturbance))
    if precision in ("float", "both"):
        reports.append(float_against_double(config, steps, build_root))
    return reports


def float_against_double(config: Config, steps: int | None = None, build_root=None,
                         progress: bool | None = None) -> FloatReport:
    runs = {p: compute_metrics(closed_loop(config, p, steps, build_root, progress), config)
            for p in ("double", "float")}
    d, f = runs["double"], runs["float"]
    return FloatReport(steps=d["steps"], rms_double=d["rms_angle_error_deg"],
                       rms_float=f["rms_angle_error_deg"],
                       violations_double=d["constraint_violations"],
                       violations_float=f["constraint_violations"],
                       certified_double=d["certified_steps"], certified_float=f["certified_steps"],
                       max_torque_ratio_float=max(f["max_torque_ratio"]))
