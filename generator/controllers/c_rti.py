"""c-rti: the generated C SQP-RTI controller (codegen_rti.py), built and called through cffi.

The controller is generated into a temporary directory, built into a shared library (cached
by the hash of its sources, cbuild.py) and loaded. step() calls <name>_step on `workspace`
(the opaque block of <name>.h); `internal` is the same memory seen through its layout
(<name>_workspace_layout of <name>_internal.h), for the lockstep comparison with python-rti.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.config import Config
from attitude_nmpc.controllers.base import InputRefused, StepResult


class CRtiController:
    name = "c-rti"

    def __init__(self, config: Config, precision: str = "double", build_root=None,
                 c_name: str | None = None):
        self.config = config
        self.precision = precision
        self.c_name = codegen_rti.check_name(c_name or config.name)
        with tempfile.TemporaryDirectory(prefix="attitude_nmpc_c_rti_") as tmp:
            codegen_rti.generate(config, tmp, self.c_name, precision)
            cdef = codegen_rti.cdef(config, self.c_name, precision)
            suffix = "_float" if precision == "float" else ""
            self.library = cbuild.build_and_load(Path(tmp), f"{self.c_name}{suffix}", cdef,
                                                 build_root=build_root)
        self.ffi, self.lib = self.library.ffi, self.library.lib
        n = self.c_name
        self._step = getattr(self.lib, f"{n}_step")
        self._init = getattr(self.lib, f"{n}_init")
        self.workspace = self.ffi.new(f"{n}_workspace *")
        self.internal = self.ffi.cast(f"{n}_workspace_layout *", self.workspace)
        self.info = self.ffi.new(f"{n}_info *")
        self._x = self.ffi.new(f"{n}_real[6]")
        self._eta_d = self.ffi.new(f"{n}_real[3]")
        self._u = self.ffi.new(f"{n}_real[3]")
        self.reset()

    def reset(self) -> None:
        status = self._init(self.workspace)
        if status != 0:
            raise RuntimeError(f"{self.c_name}_init returned {status}")

    def status_message(self, status: int) -> str:
        text = getattr(self.lib, f"{self.c_name}_status_message")(int(status))
        return self.ffi.string(text).decode()

    def step(self, x, eta_d) -> StepResult:
        self._x[0:6] = [float(v) for v in x]
        self._eta_d[0:3] = [float(v) for v in eta_d]
        start = time.perf_counter()
        status = self._step(self.workspace, self._x, self._eta_d, self._u, self.info)
        elapsed = (time.perf_counter() - start) * 1e6
        info = self.info
        if status < 0:
            raise InputRefused(f"{self.c_name}_step refused its input: "
                             f"{self.status_message(status)} (status {status})")
        return StepResult(
            u=np.array(self.ffi.unpack(self._u, 3), dtype=float), status=int(status),
            eps=float(info.eps),
            solve_us=elapsed, qp_solves=int(info.qp_solves),
            details={"qp_iterations": int(info.qp_iterations),
                     "multiplier_steps": int(info.multiplier_steps),
                     "cost": float(info.cost), "lam": float(info.lam),
                     "qp_status": int(info.qp_status),
                     "state_slack": float(info.state_slack),
                     "terminal_slack": float(info.terminal_slack),
                     "cost_increase": float(info.cost_increase),
                     **self._disturbance_details(info)})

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
