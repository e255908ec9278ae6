"""The calls of a generated controller's C API through cffi, for both backends (c_rti.py,
c_ipopt.py): the caller-owned workspace (the opaque block of <name>.h), `internal` (the same
memory seen through <name>_workspace_layout of <name>_internal.h, for the lockstep tests),
<name>_init, <name>_step and <name>_status_message."""
from __future__ import annotations

import time

import numpy as np

from attitude_nmpc.build.cbuild import Library
from attitude_nmpc.controllers.base import InputRefused


class GeneratedController:
    def __init__(self, library: Library, c_name: str):
        self.library, self.c_name = library, c_name
        self.ffi, self.lib = library.ffi, library.lib
        self._step = getattr(self.lib, f"{c_name}_step")
        self._init = getattr(self.lib, f"{c_name}_init")
        self.workspace = self.ffi.new(f"{c_name}_workspace *")
        self.internal = self.ffi.cast(f"{c_name}_workspace_layout *", self.workspace)
        self.info = self.ffi.new(f"{c_name}_info *")
        self._x = self.ffi.new(f"{c_name}_real[6]")
        self._eta_d = self.ffi.new(f"{c_name}_real[3]")
        self._u = self.ffi.new(f"{c_name}_real[3]")

    def reset(self) -> None:
        status = self._init(self.workspace)
        if status != 0:
            raise RuntimeError(f"{self.c_name}_init returned {status}: "
                               f"{self.status_message(status)}")

    def status_message(self, status: int) -> str:
        text = getattr(self.lib, f"{self.c_name}_status_message")(int(status))
        return self.ffi.string(text).decode()

    def call_step(self, x, eta_d) -> tuple[int, float, np.ndarray]:
        """<name>_step(ws, x, eta_d, u, info): (status, its wall time in us, u); bad input
        raises InputRefused. self.info holds the step's <name>_info."""
        self._x[0:6] = [float(v) for v in x]
        self._eta_d[0:3] = [float(v) for v in eta_d]
        start = time.perf_counter()
        status = self._step(self.workspace, self._x, self._eta_d, self._u, self.info)
        elapsed = (time.perf_counter() - start) * 1e6
        if status < 0:
            raise InputRefused(f"{self.c_name}_step refused its input: "
                               f"{self.status_message(status)} (status {status})")
        return int(status), elapsed, np.array(self.ffi.unpack(self._u, 3), dtype=float)
