"""c-ipopt: the generated Ipopt backend (codegen/ipopt.py), built and called through cffi.

The controller is generated into a temporary directory, built into a shared library against
an Ipopt installation (build/ipopt.py; cached by the hash of its sources and flags,
cbuild.py) and loaded. step() calls <name>_step. The workspace is opaque to C callers; the
cdef also declares its layout (<name>_internal.h), which `layout` reads through a cast for
the lockstep comparison with python-ipopt. Ipopt's problem object is released by close()
(or when the controller is garbage-collected).
"""
from __future__ import annotations

import tempfile
import weakref
from pathlib import Path

import numpy as np

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import ipopt as codegen_ipopt
from attitude_nmpc.config import Config
from attitude_nmpc.build.ipopt import IpoptInstallation, system_ipopt
from attitude_nmpc.problem.model import NU, NX
from attitude_nmpc.problem.ocp import Plan
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers.generated import GeneratedController


def build_library(config: Config, c_name: str, ipopt: IpoptInstallation,
                  build_root=None) -> cbuild.Library:
    """Generate, build (cached) and load the controller `c_name` against `ipopt`."""
    generated = codegen_ipopt.build(config, c_name)
    with tempfile.TemporaryDirectory(prefix="attitude_nmpc_c_ipopt_") as tmp:
        codegen_ipopt.write_files(Path(tmp), generated.files, [])
        suffix = "_ipopt" + "".join(str(v) for v in ipopt.major_minor)
        return cbuild.build_and_load(Path(tmp), c_name + suffix, generated.cdef(),
                                     build_root=build_root, extra_flags=ipopt.flags,
                                     libraries=("ipopt", "m"))


class CIpoptController(GeneratedController):
    name = "c-ipopt"

    def __init__(self, config: Config, build_root=None, c_name: str | None = None,
                 ipopt: IpoptInstallation | None = None):
        self.config = config
        c_name = codegen_ipopt.check_name(c_name or config.name)
        self.ipopt = ipopt or system_ipopt()
        super().__init__(build_library(config, c_name, self.ipopt, build_root), c_name)
        self.N = config.controller.horizon_steps
        self._finalizer = weakref.finalize(self, getattr(self.lib, f"{c_name}_free"),
                                           self.workspace)
        self.reset()

    def close(self) -> None:
        """Release Ipopt's memory (the controller cannot step afterwards)."""
        self._finalizer()

    @property
    def plan(self) -> Plan | None:
        """The plan applied at the last sample (None after init or a CTC fallback)."""
        ws = self.internal
        if not ws.has_plan:
            return None
        u = np.frombuffer(self.ffi.buffer(ws.plan_u), dtype=float).reshape(self.N, NU)
        x = np.frombuffer(self.ffi.buffer(ws.plan_x), dtype=float).reshape(self.N + 1, NX)
        return Plan(u.copy(), x.copy())

    def step(self, x, eta_d) -> StepResult:
        status, elapsed, u = self.call_step(x, eta_d)
        info = self.info
        ipopt_status = codegen_ipopt.IPOPT_RETURN_STATUS.get(
            int(info.ipopt_status), f"unknown Ipopt status {info.ipopt_status}")
        return StepResult(
            u=u, status=status, eps=float(info.eps), solve_us=elapsed,
            solves=int(info.nlp_solves),
            details={"ipopt_iterations": int(info.nlp_iterations), "ipopt_status": ipopt_status,
                     "cost": float(info.cost), "max_margin": float(info.max_margin)})


def make(config: Config, precision: str = "double", build_root=None) -> CIpoptController:
    codegen_ipopt.check_precision(precision)
    return CIpoptController(config, build_root=build_root)
