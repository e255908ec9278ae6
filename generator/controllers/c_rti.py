"""c-rti: the generated C SQP-RTI controller (codegen/rti.py), built and called through cffi.

The controller is generated into a temporary directory, built into a shared library (cached
by the hash of its sources, cbuild.py) and loaded. step() calls <name>_step on `workspace`
(the opaque block of <name>.h); `internal` is the same memory seen through its layout
(<name>_workspace_layout of <name>_internal.h), for the lockstep comparison with python-rti.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.config import Config
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers.generated import GeneratedController


class CRtiController(GeneratedController):
    name = "c-rti"

    def __init__(self, config: Config, precision: str = "double", build_root=None,
                 c_name: str | None = None):
        self.config = config
        self.precision = precision
        c_name = codegen_rti.check_name(c_name or config.name)
        with tempfile.TemporaryDirectory(prefix="attitude_nmpc_c_rti_") as tmp:
            codegen_rti.generate(config, tmp, c_name, precision)
            cdef = codegen_rti.cdef(config, c_name, precision)
            suffix = "_float" if precision == "float" else ""
            library = cbuild.build_and_load(Path(tmp), f"{c_name}{suffix}", cdef,
                                            build_root=build_root)
        super().__init__(library, c_name)
        self.reset()

    def step(self, x, eta_d) -> StepResult:
        status, elapsed, u = self.call_step(x, eta_d)
        info = self.info
        return StepResult(
            u=u, status=status, eps=float(info.eps), solve_us=elapsed,
            solves=int(info.qp_solves),
            details={"qp_iterations": int(info.qp_iterations),
                     "multiplier_steps": int(info.multiplier_steps),
                     "work": int(info.work),
                     "cost": float(info.cost), "lam": float(info.lam),
                     "qp_status": int(info.qp_status),
                     "state_slack": float(info.state_slack),
                     "terminal_slack": float(info.terminal_slack),
                     "cost_decrease_failed": float(info.cost_decrease_failed),
                     **self._disturbance_details(info),
                     **({} if self.config.actuator is None else {
                         "applied_torque": np.array(self.ffi.unpack(info.applied_torque, 3),
                                                    dtype=float)})})

    def _disturbance_details(self, info) -> dict:
        """d_hat and its reset flag, with a [disturbance] table (as python-rti reports them)."""
        if self.config.disturbance is None:
            return {}
        return {"disturbance": np.array(self.ffi.unpack(info.disturbance, 3), dtype=float),
                "disturbance_reset": float(info.disturbance_reset)}


def make(config: Config, precision: str = "double", build_root=None) -> CRtiController:
    if precision not in ("double", "float"):
        raise ValueError(f"precision must be 'double' or 'float', got {precision!r}")
    return CRtiController(config, precision=precision, build_root=build_root)
