"""Builds the C runtime's QP/QCQP solver (c_runtime/) as a shared library with the system cc
and wraps it with cffi (ABI mode), returning the numpy mirror's result types, so that the
tests can compare the two. A test nmpc_rt_config.h is written next to the library.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import cffi
import numpy as np

from attitude_nmpc.reference import qp as pyqp
from attitude_nmpc.resources import c_runtime_dir

WARNINGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wdouble-promotion", "-Werror"]

_CONFIG = """#ifndef NMPC_RT_CONFIG_H
#define NMPC_RT_CONFIG_H
#define NMPC_RT_PREFIX {prefix}
#define NMPC_RT_SINGLE_PRECISION {single}
#define NMPC_RT_QP_NMAX {nmax}
#define NMPC_RT_QP_MMAX {mmax}
#define NMPC_RT_QCQP_PMAX {pmax}
#endif
"""

# Exposes the struct sizes, so that the cffi declarations below are checked against the C.
_SIZES = """#include <stddef.h>
#include "qcqp.h"
size_t NMPC_RT(sizeof_qp_problem)(void) { return sizeof(NMPC_RT(qp_problem)); }
size_t NMPC_RT(sizeof_qp_result)(void) { return sizeof(NMPC_RT(qp_result)); }
size_t NMPC_RT(sizeof_qcqp_result)(void) { return sizeof(NMPC_RT(qcqp_result)); }
size_t NMPC_RT(sizeof_qcqp_ellipsoid)(void) { return sizeof(NMPC_RT(qcqp_ellipsoid)); }
size_t NMPC_RT(sizeof_qcqp_limits)(void) { return sizeof(NMPC_RT(qcqp_limits)); }
size_t NMPC_RT(sizeof_qcqp_workspace)(void) { return sizeof(NMPC_RT(qcqp_workspace)); }
"""

_CDEF = """
typedef struct {{
    int n; int m;
    const {real} *H; const {real} *g; const {real} *A;
    const {real} *lbA; const {real} *ubA; const {real} *lb; const {real} *ub;
    int ldh; int lda; const int *row_end;
    const {real} *T; const {real} *H_w; int ldt;
}} qp_problem;
typedef struct {{ int size; int constraint[{nmax}]; int side[{nmax}]; }} qp_working_set;
typedef struct {{
    int status; int iterations;
    {real} z[{nmax}]; {real} y_rows[{mmax}]; {real} y_bounds[{nmax}];
    qp_working_set active;
}} qp_result;
typedef struct {{
    int p; const {real} *Lq; const {real} *cq; {real} r2; int ldl; const {real} *Lq_w;
}} qcqp_ellipsoid;
typedef struct {{
    int status; {real} lam; {real} h; int multiplier_steps; int iterations; int work;
    int resumable; qp_result qp;
}} qcqp_result;
int {prefix}qp_solve(void *ws, const qp_problem *qp, const qp_working_set *warm,
                     int max_iterations, qp_result *result);
typedef struct {{
    {real} lam_max; int max_iterations; int max_multiplier_steps; int max_work;
    {real} tolerance;
}} qcqp_limits;
int {prefix}qcqp_solve(void *ws, const qp_problem *qp, const qcqp_ellipsoid *ellipsoid,
                       const qp_working_set *warm, {real} lam_start, const qcqp_limits *limits,
                       int resume, qcqp_result *result);
int {prefix}qcqp_relaxed_after_hard(void *ws, const qp_problem *qp,
                                    const qcqp_ellipsoid *ellipsoid, const qcqp_limits *limits,
                                    qcqp_result *result);
typedef struct {{
    int qp; int resume; int hessian; int warm_start; int iteration; int model; int change;
}} qcqp_work;
void {prefix}qcqp_work_charges(int n, int p, qcqp_work *charges);
const char *{prefix}qp_status_message(int status);
size_t {prefix}sizeof_qp_problem(void);
size_t {prefix}sizeof_qp_result(void);
size_t {prefix}sizeof_qcqp_result(void);
size_t {prefix}sizeof_qcqp_ellipsoid(void);
size_t {prefix}sizeof_qcqp_limits(void);
size_t {prefix}sizeof_qcqp_workspace(void);
"""


def build_runtime(out_dir: Path, precision: str, nmax: int = 40, mmax: int = 60,
                  pmax: int = 6, extra_flags: tuple[str, ...] = ("-O2",),
                  extra_sources: tuple[Path, ...] = (), extra_cdef: str = "") -> "CRuntime":
    """Compile c_runtime/*.c with a test config into out_dir/lib<prefix>.so and load it.
    extra_sources are compiled in too (their functions, declared in extra_cdef with the
    placeholders {prefix} and {real}, are then reachable as runtime.lib.<prefix><name>)."""
    if precision not in ("double", "float"):
        raise ValueError(f"precision must be double or float, got {precision!r}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    prefix = f"qp_test_{precision[0]}_"
    (out_dir / "nmpc_rt_config.h").write_text(_CONFIG.format(
        prefix=prefix, single=int(precision == "float"), nmax=nmax, mmax=mmax, pmax=pmax))
    (out_dir / "sizes.c").write_text(_SIZES)
    runtime = c_runtime_dir() / "qp"
    sources = (sorted(str(p) for p in runtime.glob("*.c")) + [str(out_dir / "sizes.c")]
               + [str(p) for p in extra_sources])
    library = out_dir / f"lib{prefix}.so"
    command = ["cc", *WARNINGS, *extra_flags, "-fPIC", "-shared", "-I", str(out_dir), "-I",
               str(runtime), *sources, "-o", str(library), "-lm"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return CRuntime(library, precision, prefix, nmax, mmax, pmax,
                    extra_cdef.format(prefix=prefix, real=precision))


class CRuntime:
    """The C solver behind the numpy mirror's interface (solve_qp, solve_qcqp)."""

    def __init__(self, library: Path, precision: str, prefix: str, nmax: int, mmax: int,
                 pmax: int, extra_cdef: str = ""):
        self.precision = precision
        self.dtype = np.float64 if precision == "double" else np.float32
        self.nmax, self.mmax, self.pmax = nmax, mmax, pmax
        self.ffi = cffi.FFI()
        self.prefix = prefix
        self.ffi.cdef(_CDEF.format(real=precision, nmax=nmax, mmax=mmax, prefix=prefix)
                      + extra_cdef)
        self.lib = self.ffi.dlopen(str(library))
        self._fn = {name: getattr(self.lib, prefix + name) for name in (
            "qp_solve", "qcqp_solve", "qcqp_relaxed_after_hard", "qcqp_work_charges",
            "qp_status_message", "sizeof_qp_problem", "sizeof_qp_result", "sizeof_qcqp_result", "sizeof_qcqp_ellipsoid",
            "sizeof_qcqp_limits", "sizeof_qcqp_workspace")}
        for struct in ("qp_problem", "qp_result", "qcqp_result", "qcqp_ellipsoid",
                       "qcqp_limits"):
            c_size = self._fn["sizeof_" + struct]()
            if self.ffi.sizeof(struct) != c_size:
                raise RuntimeError(f"cffi layout of {struct} ({self.ffi.sizeof(struct)} bytes) "
                                   f"differs from the C one ({c_size} bytes)")
        # One workspace (the QCQP one contains the QP one as its first member).
        self.workspace = self.ffi.new("char[]", self._fn["sizeof_qcqp_workspace"]())

    def status_message(self, status: int) -> str:
        return self.ffi.string(self._fn["qp_status_message"](status)).decode()

    def _array(self, values, keep: list):
        data = np.ascontiguousarray(np.asarray(values, dtype=self.dtype).reshape(-1))
        keep.append(data)
        return self.ffi.cast(f"{self.precision} *", self.ffi.from_buffer(data))

    def _matrix(self, values, columns: int, padding: int, keep: list):
        """A row-major matrix with `padding` extra entries per row (NaN: a read out of
        place would show) and its row stride (0 when contiguous)."""
        rows = np.asarray(values, dtype=self.dtype).reshape(-1, columns)
        padded = np.full((rows.shape[0], columns + padding), np.nan, dtype=self.dtype)
        padded[:, :columns] = rows
        return self._array(padded, keep), (columns + padding if padding else 0)

    def _problem(self, problem: pyqp.QPProblem, keep: list, padding: int = 0):
        qp = self.ffi.new("qp_problem *")
        qp.n = problem.H.shape[0]
        qp.m = np.asarray(problem.A).reshape(-1, qp.n).shape[0]
        for name in ("g", "lbA", "ubA", "lb", "ub"):
            setattr(qp, name, self._array(getattr(problem, name), keep))
        qp.H, qp.ldh = self._matrix(problem.H, qp.n, padding, keep)
        qp.A, qp.lda = self._matrix(problem.A, qp.n, padding, keep)
        if problem.T is not None:
            qp.T, qp.ldt = self._matrix(problem.T, qp.n, padding, keep)
        if problem.H_w is not None:  # H's stride (qp.h)
            qp.H_w, _ = self._matrix(problem.H_w, qp.n, padding, keep)
        keep.append(qp)
        return qp

    def _working_set(self, ws: pyqp.WorkingSet | None):
        if ws is None:
            return self.ffi.NULL
        c_ws = self.ffi.new("qp_working_set *")
        c_ws.size = len(ws.constraints)
        for k, (c, side) in enumerate(zip(ws.constraints, ws.sides)):
            c_ws.constraint[k] = c
            c_ws.side[k] = side
        return c_ws

    def _qp_result(self, r, n: int, m: int) -> pyqp.QPResult:
        active = pyqp.WorkingSet(tuple(r.active.constraint[k] for k in range(r.active.size)),
                                 tuple(r.active.side[k] for k in range(r.active.size)))
        return pyqp.QPResult(
            z=np.array([r.z[k] for k in range(n)], dtype=float), status=r.status,
            active=active, y_rows=np.array([r.y_rows[k] for k in range(m)], dtype=float),
            y_bounds=np.array([r.y_bounds[k] for k in range(n)], dtype=float),
            iterations=r.iterations)

    def solve_qp(self, problem: pyqp.QPProblem, warm_start: pyqp.WorkingSet | None = None,
                 max_iterations: int = 1000, padding: int = 0) -> pyqp.QPResult:
        """padding > 0: H and A stored with that many extra entries per row (strides)."""
        keep: list = []
        qp = self._problem(problem, keep, padding)
        result = self.ffi.new("qp_result *")
        self._fn["qp_solve"](self.workspace, qp, self._working_set(warm_start),
                             max_iterations, result)
        return self._qp_result(result, qp.n, qp.m)

    def work_charges(self, n: int, p: int) -> pyqp.WorkCharges:
        """qcqp_work_charges: the charges of a search at n variables and p ellipsoid rows."""
        charges = self.ffi.new("qcqp_work *")
        self._fn["qcqp_work_charges"](n, p, charges)
        return pyqp.WorkCharges(charges.qp, charges.resume, charges.hessian,
                                charges.warm_start, charges.iteration, charges.model,
                                charges.change)

    def solve_qcqp(self, problem: pyqp.QPProblem, Lq, cq, r2: float,
                   warm_start: pyqp.WorkingSet | None = None, lam_start: float = 0.0,
                   lam_max: float = np.inf, max_iterations: int = 1000,
                   max_multiplier_steps: int = 20, tolerance: float = 1e-6,
                   max_work: int = pyqp.UNLIMITED_WORK, padding: int = 0,
                   Lq_w=None) -> pyqp.QCQPResult:
        """padding > 0: H, A and Lq stored with that many extra entries per row. Lq_w: Lq T
        with the problem's change of variables T."""
        keep: list = []
        qp = self._problem(problem, keep, padding)
        ellipsoid = self._ellipsoid(qp.n, Lq, cq, r2, padding, keep, Lq_w)
        result = self.ffi.new("qcqp_result *")
        limits = self._limits(lam_max, max_iterations, max_multiplier_steps, max_work,
                              tolerance)
        self._fn["qcqp_solve"](self.workspace, qp, ellipsoid, self._working_set(warm_start),
                               lam_start, limits, 0, result)
        return self._qcqp_result(result, qp.n, qp.m)

    def resume_qcqp(self, problem: pyqp.QPProblem, Lq, cq, r2: float, lam: float,
                    lam_max: float = np.inf, max_iterations: int = 1000,
                    max_multiplier_steps: int = 20, tolerance: float = 1e-6,
                    max_work: int = pyqp.UNLIMITED_WORK) -> pyqp.QCQPResult:
        """qcqp_solve with resume = 1: continues the last solve_qcqp, whose result was
        resumable (the workspace untouched since), on this problem (the same H, A and Lq)."""
        keep: list = []
        qp = self._problem(problem, keep)
        ellipsoid = self._ellipsoid(qp.n, Lq, cq, r2, 0, keep)
        result = self.ffi.new("qcqp_result *")
        limits = self._limits(lam_max, max_iterations, max_multiplier_steps, max_work,
                              tolerance)
        self._fn["qcqp_solve"](self.workspace, qp, ellipsoid, self.ffi.NULL, lam, limits, 1,
                               result)
        return self._qcqp_result(result, qp.n, qp.m)

    def relaxed_after_hard(self, problem: pyqp.QPProblem, Lq, cq, r2: float, lam_max: float,
                           max_iterations: int, max_multiplier_steps: int = 0,
                           tolerance: float = 1e-6,
                           max_work: int = pyqp.UNLIMITED_WORK) -> pyqp.QCQPResult | None:
        """qcqp_relaxed_after_hard after the last solve_qcqp (a hard one of the same
        problem): its result, or None when it does not apply (the C returns 0)."""
        keep: list = []
        qp = self._problem(problem, keep)
        ellipsoid = self._ellipsoid(qp.n, Lq, cq, r2, 0, keep)
        result = self.ffi.new("qcqp_result *")
        limits = self._limits(lam_max, max_iterations, max_multiplier_steps, max_work,
                              tolerance)
        if not self._fn["qcqp_relaxed_after_hard"](self.workspace, qp, ellipsoid, limits,
                                                   result):
            return None
        return self._qcqp_result(result, qp.n, qp.m)

    def _limits(self, lam_max: float, max_iterations: int, max_multiplier_steps: int,
                max_work: int, tolerance: float):
        limits = self.ffi.new("qcqp_limits *")
        limits.lam_max = lam_max
        limits.max_iterations = max_iterations
        limits.max_multiplier_steps = max_multiplier_steps
        limits.max_work = max_work
        limits.tolerance = tolerance
        return limits

    def _ellipsoid(self, n: int, Lq, cq, r2: float, padding: int, keep: list, Lq_w=None):
        ellipsoid = self.ffi.new("qcqp_ellipsoid *")
        ellipsoid.p = np.asarray(cq).reshape(-1).shape[0]
        ellipsoid.Lq, ellipsoid.ldl = self._matrix(Lq, n, padding, keep)
        if Lq_w is not None:  # Lq's stride (qcqp.h)
            ellipsoid.Lq_w, _ = self._matrix(Lq_w, n, padding, keep)
        ellipsoid.cq = self._array(cq, keep)
        ellipsoid.r2 = r2
        keep.append(ellipsoid)
        return ellipsoid

    def _qcqp_result(self, result, n: int, m: int) -> pyqp.QCQPResult:
        inner = self._qp_result(result.qp, n, m)
        return pyqp.QCQPResult(z=inner.z.copy(), status=result.status, lam=float(result.lam),
                               h=float(result.h), multiplier_steps=result.multiplier_steps,
                               iterations=result.iterations, qp=inner, work=result.work,
                               resumable=bool(result.resumable))
