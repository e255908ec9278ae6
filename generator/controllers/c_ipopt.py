"""c-ipopt: the generated Ipopt backend (codegen_ipopt.py), built and called through cffi.

The controller is generated into a temporary directory, built into a shared library against
an Ipopt installation (ipopt_build.py; cached by the hash of its sources and flags,
cbuild.py) and loaded. step() calls <name>_step. The workspace is opaque to C callers; the
cdef also declares its layout (<name>_internal.h), which `layout` reads through a cast for
the lockstep comparison with python-ipopt. Ipopt's problem object is released by close()
(or when the controller is garbage-collected).
"""
from __future__ import annotations

import tempfile
import time
import weakref
from pathlib import Path

import numpy as np

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import ipopt as codegen_ipopt
from attitude_nmpc.config import Config
from attitude_nmpc.build.ipopt import IpoptInstallation, system_ipopt
from attitude_nmpc.problem.model import NU, NX
from attitude_nmpc.problem.ocp import Plan
from attitude_nmpc.controllers.base import InputRefused, StepResult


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


class CIpoptController:
    name = "c-ipopt"

    def __init__(self, config: Config, build_root=None, c_name: str | None = None,
                 ipopt: IpoptInstallation | None = None):
        self.config = config
        self.c_name = codegen_ipopt.check_name(c_name or config.name)
        self.ipopt = ipopt or system_ipopt()
        self.library = build_library(config, self.c_name, self.ipopt, build_root)
        self.ffi, self.lib = self.library.ffi, self.library.lib
        n = self.c_name
        self._step = getattr(self.lib, f"{n}_step")
        self._init = getattr(self.lib, f"{n}_init")
        self.workspace = self.ffi.new(f"{n}_workspace *")
        self.layout = self.ffi.cast(f"{n}_workspace_layout *", self.workspace)
        self.info = self.ffi.new(f"{n}_info *")
        self._x = self.ffi.new(f"{n}_real[6]")
        self._eta_d = self.ffi.new(f"{n}_real[3]")
        self._u = self.ffi.new(f"{n}_real[3]")
        self.N = config.controller.horizon_steps
        self._finalizer = weakref.finalize(self, getattr(self.lib, f"{n}_free"), self.workspace)
        self.reset()

    def reset(self) -> None:
        status = self._init(self.workspace)
        if status != 0:
            raise RuntimeError(f"{self.c_name}_init returned {status}: "
                               f"{self.status_message(status)}")

    def close(self) -> None:
        """Release Ipopt's memory (the controller cannot step afterwards)."""
        self._finalizer()

    def status_message(self, status: int) -> str:
        text = getattr(self.lib, f"{self.c_name}_status_message")(int(status))
        return self.ffi.string(text).decode()

    @property
    def plan(self) -> Plan | None:
        """The plan applied at the last sample (None after init or a CTC fallback)."""
        ws = self.layout
        if not ws.has_plan:
            return None
        u = np.frombuffer(self.ffi.buffer(ws.plan_u), dtype=float).reshape(self.N, NU)
        x = np.frombuffer(self.ffi.buffer(ws.plan_x), dtype=float).reshape(self.N + 1, NX)
        return Plan(u.copy(), x.copy())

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
        ipopt_status = codegen_ipopt.IPOPT_RETURN_STATUS.get(
            int(info.ipopt_status), f"unknown Ipopt status {info.ipopt_status}")
        return StepResult(
            u=np.array(self.ffi.unpack(self._u, 3), dtype=float), status=int(status),
            eps=float(info.eps), solve_us=elapsed, qp_solves=int(info.nlp_solves),
            details={"ipopt_iterations": int(info.nlp_iterations), "ipopt_status": ipopt_status,
                     "cost": float(info.cost), "max_margin": float(info.max_margin)})


def make(config: Config, precision: str = "double", build_root=None) -> CIpoptController:
    codegen_ipopt.check_precision(precision)
    return CIpoptController(config, build_root=build_root)
