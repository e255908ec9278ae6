"""`attitude-nmpc verify CONFIG --backend ipopt`: the generated Ipopt controller in lockstep
with python-ipopt.

On the whole `paper` scenario (its 1500 steps, unless `steps` says otherwise), the simulated
vehicle is driven by python-ipopt; at every step the same measured state and set point go
to python-ipopt and, through cffi, to the generated C controller built against the system's
Ipopt (Debian's 3.11; CasADi bundles 3.14); with `input_delay_steps = 1` the vehicle
applies each torque one sample late, as both controllers plan for, and the C is given the
torque in flight that the plant gets (python-ipopt's), as the RTI lockstep does. Checked:
on the steps where both converged, the torques agree within TOLERANCE * u_max (per axis).
Reported: how many steps converged in each, the steps where the statuses differ, and for
every disagreement what each solver did (return status, iterations, the largest constraint
margin of the C plan), so that a difference can be explained.

Both sides solve the same NLP (ocp.py) with the same options from the same initial guess and
multipliers, and the two Ipopt versions take the same iterations: measured on `paper`, the
torques agree to ~1e-15 u_max (6.7e-15 over the 1500 steps, every one converged in both,
statuses identical). Both refuse the same inputs (python_ipopt.input_status); a refusal on
either side ends the run as a failure, since the scenario has none. What can make them differ is the evaluation of the
derivatives (CasADi's SX virtual machine in Python, the generated C here: rounding only) on
an ill-conditioned step, where it can change Ipopt's path, e.g. when the terminal constraint
is active with a vanishing multiplier.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from attitude_nmpc.codegen.rti import GenerateError
from attitude_nmpc.config import Config
from attitude_nmpc.controllers.c_ipopt import CIpoptController
from attitude_nmpc.controllers.python_ipopt import PythonIpoptController
from attitude_nmpc.problem.ipopt_options import CONVERGED
from attitude_nmpc.build.ipopt import IpoptInstallation, IpoptNotFound, casadi_ipopt, system_ipopt
from attitude_nmpc.simulation.plant import Plant, PlantOptions
from attitude_nmpc.simulation.scenarios import paper

TOLERANCE = 1e-6  # torques agree within this fraction of u_max on steps where both converged


@dataclass
class StepRecord:
    k: int
    python_status: int
    c_status: int
    python_ipopt: str
    c_ipopt: str
    python_iterations: int
    c_iterations: int
    difference: float  # max_i |u_py,i - u_c,i| / u_max,i
    c_max_margin: float


@dataclass
class LockstepReport:
    steps: int
    c_ipopt_version: str
    python_ipopt_version: str
    python_converged: int = 0
    c_converged: int = 0
    both_converged: int = 0
    status_equal: int = 0
    max_difference: float = 0.0  # over the steps where both converged
    worst_step: int = -1
    disagreements: list[StepRecord] = field(default_factory=list)  # > TOLERANCE, both conv.
    status_mismatches: list[StepRecord] = field(default_factory=list)
    seconds: float = 0.0  # wall time of the closed loop (both controllers and the plant)

    @property
    def passed(self) -> bool:
        return self.both_converged > 0 and not self.disagreements

    def summary(self) -> str:
        lines = [
            f"lockstep: generated C (Ipopt {self.c_ipopt_version}) against python-ipopt "
            f"(CasADi {ca.__version__}, Ipopt {self.python_ipopt_version}), paper scenario, "
            f"{self.steps} steps, the same measured state to both ({self.seconds:.1f} s)",
            f"  Ipopt converged: python-ipopt {self.python_converged}, C {self.c_converged}, "
            f"both {self.both_converged}; statuses equal on {self.status_equal} steps",
            f"  torques on the steps where both converged: max difference "
            f"{self.max_difference:.3g} u_max (step {self.worst_step}), tolerance "
            f"{TOLERANCE:g} u_max: {'PASS' if self.passed else 'FAIL'}",
        ]
        for title, records in (("beyond the tolerance", self.disagreements),
                               ("with different statuses", self.status_mismatches)):
            if not records:
                continue
            lines.append(f"  {len(records)} steps {title} (first 10):")
            for r in records[:10]:
                lines.append(
                    f"    step {r.k}: python {r.python_ipopt} ({r.python_iterations} it, "
                    f"status {r.python_status}), C {r.c_ipopt} ({r.c_iterations} it, status "
                    f"{r.c_status}, largest margin {r.c_max_margin:.3g}), torque difference "
                    f"{r.difference:.3g} u_max")
        if self.status_mismatches or self.disagreements:
            lines.append("  (a step where the two converge to different points is a step "
                         "where Ipopt's path depends on rounding: a degenerate or nearly "
                         "infeasible OCP; the margins above show how close it was)")
        return "\n".join(lines)


def lockstep(config: Config, steps: int | None = None, ipopt: IpoptInstallation | None = None,
             build_root=None, disturbance=(0.0, 0.0, 0.0)) -> LockstepReport:
    scenario = paper(config, steps)
    steps = steps or scenario.length
    ipopt = ipopt or system_ipopt()
    c = CIpoptController(config, build_root=build_root, ipopt=ipopt)
    reference = PythonIpoptController(config)
    try:
        python_version = casadi_ipopt().version
    except IpoptNotFound:
        python_version = "bundled with CasADi"
    report = LockstepReport(steps=steps, c_ipopt_version=ipopt.version,
                            python_ipopt_version=python_version)
    u_max = np.array(config.constraints.torque_max)
    # With input_delay_steps = 1 the vehicle has the delay the controllers plan for.
    plant = Plant(config, PlantOptions(input_delay=bool(config.controller.input_delay_steps),
                                       disturbance=tuple(disturbance)))
    start = time.perf_counter()
    try:
        for k in range(steps):
            x = plant.measure()
            eta_d = scenario.eta_d(k)
            py = reference.step(x, eta_d)
            cc = c.step(x, eta_d)
            if config.controller.input_delay_steps:
                # The torque in flight is an input of a delay-compensated controller, like x:
                # both must predict with the one the plant really gets (python-ipopt's). Left
                # to its own, the C would feed its rounding differences back through the
                # prediction, and they grow by the controller's gain every sample.
                for i, value in enumerate(py.u):
                    c.internal.in_flight[i] = value
            record = StepRecord(
                k=k, python_status=py.status, c_status=cc.status,
                python_ipopt=py.details["ipopt_status"], c_ipopt=cc.details["ipopt_status"],
                python_iterations=py.details["ipopt_iterations"],
                c_iterations=cc.details["ipopt_iterations"],
                difference=float(np.max(np.abs(py.u - cc.u) / u_max)),
                c_max_margin=cc.details["max_margin"])
            py_converged = record.python_ipopt in CONVERGED
            c_converged = record.c_ipopt in CONVERGED
            report.python_converged += py_converged
            report.c_converged += c_converged
            report.status_equal += py.status == cc.status
            if py.status != cc.status:
                report.status_mismatches.append(record)
            if py_converged and c_converged:
                report.both_converged += 1
                if record.difference > report.max_difference or report.worst_step < 0:
                    report.max_difference, report.worst_step = record.difference, k
                if record.difference > TOLERANCE:
                    report.disagreements.append(record)
            plant.advance(py.u)
    finally:
        c.close()
    report.seconds = time.perf_counter() - start
    return report


def verify(config: Config, precision: str = "double", steps: int | None = None,
           build_root=None, disturbance=(0.0, 0.0, 0.0)) -> list[LockstepReport]:
    """The check of `attitude-nmpc verify --backend ipopt` (backends.py): the lockstep with
    python-ipopt on the `paper` scenario ("both" is accepted and means double), with a
    constant disturbance torque on the plant (N m)."""
    if precision not in ("double", "both"):
        raise GenerateError("the ipopt backend is double precision only")
    return [lockstep(config, steps, build_root=build_root, disturbance=disturbance)]
