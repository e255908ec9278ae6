"""The generated C SQP-RTI controller: `generate(config, out_dir, name, precision)`.

Writes into out_dir, and nothing else:
    <name>.h             public API: status codes, the info struct, the workspace as an opaque
                         aligned block of <NAME>_WORKSPACE_BYTES, the functions
    <name>_config.h      what a user reads: the <name>_real typedef, the dimensions of the
                         API, the size of the workspace and the limits (sample time, torque
                         bounds, inertia, angle and rate limits)
    <name>_internal.h    for the controller's C and the tests only: the other dimensions and
                         scalar constants, the workspace's layout, and the declaration of
                         the configuration's arrays
    <name>_data.c        those arrays, defined once (<name>_data, constant_data)
    <name>_model.c/.h    the CasADi stage functions (one RK4 step with its Jacobians, ...)
    <name>_model_calls.h typed wrappers of those functions (model_calls.py)
    nmpc_rt_config.h     the configuration of the QP runtime (c_runtime/qp/nmpc_rt.h)
    nmpc_rti_config.h    the names of the controller for its C (c_runtime/rti/rti.h)
    qp.c, ..., api.c, .. the hand-written C of c_runtime/qp/ (the QP solver),
                         c_runtime/rti/ (the controller) and c_runtime/common/ (what it
                         shares with the Ipopt backend), copied verbatim
    CMakeLists.txt       a static library target <name> (C99, libm)
    README.md            how to call it

Every number is computed here, in Python, from the same SubproblemData as python-rti; the
templates only lay out numbers and names. `api(...)` describes the public declarations once,
for the header and for cffi's cdef (c_declarations.py); `workspace_layout(...)` the internal
one.

This module is also the C-text library of the other generators (c_literal, c_initializer,
check_name, write_files, GenerateError).
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from attitude_nmpc import __version__
from attitude_nmpc.codegen import jinja
from attitude_nmpc.codegen import stage_functions
from attitude_nmpc import statuses
from attitude_nmpc.codegen.c_declarations import (Api, Constant, ConstantData, Dim, EnumMember,
                                                  Field, Function, Parameter, Struct)
from attitude_nmpc.codegen import shared_api
from attitude_nmpc.codegen.model_calls import model_calls
from attitude_nmpc.codegen.casadi_c import PRECISIONS, CFunction, GeneratedModule, generate_module
from attitude_nmpc.config import NAME_PATTERN, Config
from attitude_nmpc.design.procedure import Design, design as run_design
from attitude_nmpc.design.estimator import with_estimator
from attitude_nmpc.reference.fallback_law import FallbackLaw
from attitude_nmpc.problem.model import NU, NX, Model, build_model, state_size
from attitude_nmpc.problem import lag_basis, work_budget
from attitude_nmpc.resources import SHARED_FOLDER, c_runtime_dir
from attitude_nmpc.problem.subproblem import (KEPT_MULTIPLIER_MAX, QCQP_TOLERANCE,
                                              ROWS_PER_STAGE, SLACK_HESSIAN, SubproblemData)

ELLIPSOID_ROWS = NX  # rows of the factor Lq of the terminal ellipsoid (p of qcqp.h; 9 with lag)
# The hand-written C copied into every controller: the QP runtime, the controller, and the
# part of it that the Ipopt backend shares (c_runtime/common/).
RUNTIME_FOLDERS = (SHARED_FOLDER, "qp", "rti")
# ... and into a controller with a [disturbance] table: the disturbance observer.
DISTURBANCE_FOLDER = "rti_disturbance"
# ws->initialized holds this after <name>_init: a zero-initialized (static) workspace that
# was never initialized is refused (status NOT_INITIALIZED).
INITIALIZED_MARK = 0x4E4D5043  # "NMPC"


class GenerateError(ValueError):
    """A bad name, precision or output directory."""


def check_name(name: str) -> str:
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise GenerateError(f"invalid controller name {name!r}: it is the C prefix of every "
                            "symbol and must match [a-z][a-z0-9_]*")
    if len(name) > 40:
        raise GenerateError(f"invalid controller name {name!r}: at most 40 characters")
    return name


def c_literal(value: float, precision: str, toward_zero: bool = False) -> str:
    """A C floating literal that parses to `value` rounded to the precision: exactly the
    double for double; for float the nearest float (shortest form), or with toward_zero the
    nearest one no larger in magnitude (for a bound: |u| <= u_max must hold exactly)."""
    value = float(value)
    if not np.isfinite(value):
        raise GenerateError(f"cannot emit the non-finite constant {value!r}")
    if precision == "float":
        single = np.float32(value)
        if toward_zero and abs(float(single)) > abs(value):
            single = np.nextafter(single, np.float32(0.0))
        return np.format_float_scientific(single, unique=True, trim="0") + "f"
    text = repr(value)
    return text if ("." in text or "e" in text) else text + ".0"


def c_initializer(values, precision: str, per_line: int = 6, toward_zero: bool = False,
                  continued: bool = True) -> str:
    """A brace initializer of the flattened (row-major) values: for a macro, its lines
    continued by backslashes; else (continued=False) for a member of a C initializer."""
    flat = [c_literal(v, precision, toward_zero)
            for v in np.asarray(values, dtype=float).ravel()]
    rows = [", ".join(flat[i:i + per_line]) for i in range(0, len(flat), per_line)]
    return "{" + ((", \\\n    " if continued else ",\n        ").join(rows)) + "}"


@dataclass(frozen=True)
class Layout:
    """Names, dimensions and constants of one generated controller."""

    name: str
    NAME: str  # upper-case prefix of the macros
    precision: str
    real: str  # <name>_real
    N: int
    nz: int
    nrows: int
    soft_nz: int  # variables of the soft subproblem: z and its slack
    soft_rows: int  # rows of the soft subproblem: each state row split into its two sides
    max_linearizations: int
    solver_storage: int  # reals reserved for the runtime's workspace (see _solver_storage)
    disturbance: bool = False  # a [disturbance] table: the observer's state and d_hat in info
    nx: int = NX  # the prediction state's size: 9 with an [actuator] table
    lag: bool = False  # an [actuator] table: the applied torque's estimate, info.applied_torque


def _solver_storage(nz: int, nrows: int, p: int) -> int:
    """Reals (an int counted as a real, which is never smaller and so covers the padding
    after it) reserved in the public workspace for the runtime's qcqp workspace, its result
    and a working set (c_runtime/qp/qcqp.h, qp.h) with NMAX = nz, MMAX = nrows, PMAX = p,
    member by member:
        qp_workspace    2 nz^2 + 12 nz + 3 m + 3
        qcqp_workspace  its qp_workspace + 10 nz + p nz + 2 p^2 + 3 p + 1 + trial and first
                        (qp_results) + first_lam, first_h, first_work, first_kept
        qp_result       4 nz + m + 3;  qcqp_result: 7 + a qp_result;  working set: 2 nz + 1
    The controller checks at compile time that they fit (a runtime that grows fails to
    build)."""
    qp_result = 4 * nz + nrows + 3
    qp_workspace = 2 * nz * nz + 12 * nz + 3 * nrows + 3
    qcqp_workspace = qp_workspace + 10 * nz + p * nz + 2 * p * p + 3 * p + 1 + 2 * qp_result + 4
    return qcqp_workspace + (7 + qp_result) + (2 * nz + 1)


def layout(config: Config, name: str, precision: str) -> Layout:
    N = config.controller.horizon_steps
    nz, nrows = NU * N, ROWS_PER_STAGE * N
    soft_nz, soft_rows = nz + 1, 2 * nrows
    nx = state_size(config)
    return Layout(name=name, NAME=name.upper(), precision=precision, real=f"{name}_real",
                  N=N, nz=nz, nrows=nrows, soft_nz=soft_nz, soft_rows=soft_rows,
                  max_linearizations=config.rti.max_linearizations,
                  solver_storage=_solver_storage(soft_nz, soft_rows, nx),
                  disturbance=config.disturbance is not None, nx=nx,
                  lag=config.actuator is not None)


def status_members(lay: Layout) -> tuple[EnumMember, ...]:
    return shared_api.status_enum(lay.name, lay.NAME).members


def _dims(lay: Layout):
    """d(macro, value): the dimension <NAME>_<macro> of the header, of that value."""
    return lambda macro, value: Dim(f"{lay.NAME}_{macro}", value)


REAL_SIZES = {"double": 8, "float": 4}


def workspace_layout(lay: Layout) -> Struct:
    """The layout behind <name>_workspace (<name>_internal.h)."""
    n, N, r = lay.name, lay.NAME, lay.real
    d = _dims(lay)
    # The prediction state: x (6), or with the lag [x, tau] (<NAME>_NX_PREDICTION, 9).
    NXd = d("NX_PREDICTION", lay.nx) if lay.lag else d("NX", NX)
    NXm = NXd.expr
    nx = lay.nx
    NUd, NZd, NRd = d("NU", NU), d("NZ", lay.nz), d("NROWS", lay.nrows)
    NEd, LINd = d("NELLIPSOID", nx), d("MAX_LINEARIZATIONS", lay.max_linearizations)
    SZd, SRd = d("SOFT_NZ", lay.soft_nz), d("SOFT_ROWS", lay.soft_rows)
    STd = Dim(f"({N}_N + 1)", lay.N + 1)
    three = Dim("3", 3)
    trace = lambda ctype, field, doc: Field(ctype, field, (LINd,), doc)
    return Struct(f"{n}_workspace_layout", (
        f"The layout of {n}_workspace (internal: it changes without notice). Set up by "
        f"{n}_init; the tests read it."), (
        Field("int", "initialized", doc=f"{INITIALIZED_MARK:#x} once {n}_init has run"),
        Field("int", "has_plan", doc="plan holds the plan to continue from (warm start)"),
        Field(r, "plan", (NZd,), "torques u_0..u_{N-1}, N m, row by row"),
        Field("int", "active_size", doc="working set of the last QP (warm start)"),
        Field("int", "active_constraint", (NZd,), "constraint numbers, c_runtime/qp/qp.h"),
        Field("int", "active_side", (NZd,), "-1 lower, +1 upper"),
        Field(r, "lam", doc="the terminal ellipsoid's multiplier of the last subproblem"),
        Field("int", "start_level", doc="relaxation level the next subproblem starts at"),
        Field("int", "resume", doc="1: the next feedback resumes the stopped relaxed QP on "
              "this linearization (the solver's factors kept)"),
        Field(r, "resume_eta_d", (Dim("3", 3),), "the set point of that QP"),
        Field("int", "has_certified", doc="certified_plan is valid for certified_eta_d"),
        Field(r, "certified_plan", (NZd,), "last certified plan, shifted every sample"),
        Field(r, "certified_eta_d", (three,), "set point it was certified for"),
        Field("int", "has_previous", doc="previous_x/u hold the last sample"),
        Field(r, "previous_x", (NXd,), "state measured at the last sample" + (
            " with the applied torque's estimate" if lay.lag else "")),
        Field(r, "previous_u", (NUd,), "torque applied at the last sample"),
        Field(r, "previous_eta_d", (three,), "set point of the last sample"),
        Field("int", "has_linearization", doc="prepared for this sample"),
        Field(r, "x_lin", (NXd,), "initial state of the linearization's rollout"),
        Field(r, "z_bar", (NZd,), "scaled plan u / u_max"),
        Field(r, "x_bar", (STd, NXd), "rollout of the plan from x_lin"),
        Field(r, "dynamics_A", (d("N", lay.N), Dim(f"{NXm} * {NXm}", nx * nx)),
              "A_k = d x_{k+1} / d x_k, row-major"),
        Field(r, "input_B", (d("N", lay.N), Dim(f"{NXm} * {N}_NU", nx * NU)),
              "Bu_k = d x_{k+1} / d u_k diag(u_max), row-major"),
        *(() if lay.lag else (  # the lag's Hessian in z comes from H_w (condensing.c)
            Field(r, "input_gain", (d("N", lay.N), Dim(f"{NXm} * {N}_NU", nx * NU)),
                  "LB_k = Lambda_{k+1} Bu_k of the condensing, row-major"),)),
        Field(r, "omega_bar", (STd, Dim("2", 2)), "omega_x, omega_y along x_bar"),
        Field(r, "omega_jac", (STd, Dim(f"2 * {NXm}", 2 * nx)),
              f"their Jacobians (2 x {nx}, row-major)"),
        Field(r, "c", (STd, NXd), "affine parts of the linearized states"),
        *(() if lay.lag else (  # the lag's QP reads H_w only (qp.h, a change of variables)
            Field(r, "qp_H", (SZd, SZd), "QP Hessian, lower triangle: the hard QP's in the "
                  "leading NZ x NZ block, the soft QP's slack last"),)),
        Field(r, "qp_g", (SZd,), "QP gradient (the soft QP's slack price last)"),
        Field(r, "qp_A", (SRd, SZd), "QP rows (phi, theta, omega_x, omega_y at k = 1..N): the "
              "hard QP's row i is row 2i; the soft QP's rows 2i (A_i z - s <= ubA_i) and 2i+1 "
              "(A_i z + s >= lbA_i), the slack's coefficient last"),
        Field(r, "lbA", (NRd,), "bounds of the hard QP's rows"),
        Field(r, "ubA", (NRd,), ""),
        Field(r, "soft_lbA", (SRd,), "bounds of the soft QP's rows"),
        Field(r, "soft_ubA", (SRd,), ""),
        Field(r, "lb", (SZd,), "-1 (the slack: 0)"),
        Field(r, "ub", (SZd,), "+1 (the slack: none)"),
        Field(r, "Lq", (NEd, SZd), "terminal ellipsoid ||Lq z + cq||^2 <= 1 (the slack's "
              "column zero); S_factor_T G_N between prepare and feedback"),
        Field(r, "cq", (NEd,), ""),
        Field(r, "y_rows", (NRd,), "multipliers of the rows in the last QP"),
        Field(r, "y_bounds", (NZd,), "multipliers of the bounds in the last QP"),
        Field(r, "stage_angles", (Dim(str(stage_functions.RK4_ANGLES),
                                          stage_functions.RK4_ANGLES),),
              "linearization scratch: the sines and cosines of one RK4 step"),
        Field(r, "cost_to_go", (Dim("1", 1) if lay.lag else Dim("2", 2),
                                Dim(f"{NXm} * {NXm}", nx * nx)),
              "condensing scratch: Lambda_N = D'(P/delta) D (condense_in_basis)" if lay.lag
              else "condensing scratch: Lambda_{k+1}, Lambda_k"),
        Field(r, "column", (Dim("2", 2), Dim(f"{NXm} * {N}_NU", nx * NU)),
              "condensing scratch: G_{k,j}, G_{k+1,j}"),
        Field(r, "candidate", (NZd,),
              "scratch plan: the shifted certified plan (cost check), the linearization plan"),
        Field(r, "rollout", (STd, NXd), "nonlinear rollout of the last checked plan"),
        Field("int", "trace_count", doc="subproblems of the last step, recorded below"),
        trace("int", "trace_qp_status", "QCQP status per subproblem"),
        trace("int", "trace_iterations", "active-set iterations per subproblem"),
        trace("int", "trace_multiplier_steps", "multiplier steps per subproblem"),
        trace("int", "trace_certified", "1 if the plan passed the check, -1 if unchecked"),
        trace("int", "trace_soft", "relaxation level: 0 hard, 1 terminal soft, 2 state soft"),
        trace(r, "trace_lam", "ellipsoid multiplier per subproblem"),
        trace(r, "trace_terminal_ratio", "terminal ratio of the check"),
        *(_observer_fields(lay) if lay.disturbance else ()),
        *(_lag_fields(lay) if lay.lag else ()),
        Field(r, "solver_storage", (d("SOLVER_STORAGE", lay.solver_storage),),
              "the QP solver's workspace (internal)"),
    ))


def _observer_fields(lay: Layout) -> tuple[Field, ...]:
    """The disturbance observer's part of the workspace (a [disturbance] table only)."""
    r, d = lay.real, _dims(lay)
    NXd = d("NX_PREDICTION", lay.nx) if lay.lag else d("NX", NX)
    NUd = d("NU", NU)
    return (
        Field("int", "has_observation", doc="observed_x/acted_u hold the last sample"),
        Field("int", "disturbance_reset", doc="1: the last update was not finite, reset to 0"),
        Field(r, "disturbance", (NUd,), "d_hat, N m: the estimate of the disturbance torque"),
        Field(r, "disturbance_lin", (NUd,), "the d_hat the linearization was made with"),
        Field(r, "observed_x", (NXd,), "the state measured at the last sample" + (
            " and the applied torque's estimate then" if lay.lag else "")),
        Field(r, "acted_u", (NUd,), "the torque that acted over the last sample"),
    )


def _lag_fields(lay: Layout) -> tuple[Field, ...]:
    """The actuator lag's part of the workspace (an [actuator] table only)."""
    r, d = lay.real, _dims(lay)
    return (
        Field(r, "applied_torque", (d("NU", NU),),
              "tau_hat, N m: the applied torque's estimate at the next measurement"),
        Field(r, "terminal_map", (Dim(f"{lay.NAME}_NU * {lay.NAME}_NU", NU * NU),),
              "M of D = blkdiag(I, M) for the linearization's set point, row-major"),
        Field(r, "qp_H_w", (d("SOFT_NZ", lay.soft_nz), d("SOFT_NZ", lay.soft_nz)),
              "the QP Hessian in the basis of the applied torques, T'HT (lower triangle; "
              "problem/lag_basis.py), laid out as qp_H"),
        Field(r, "Lq_w", (d("NELLIPSOID", lay.nx), d("SOFT_NZ", lay.soft_nz)),
              "Lq T: the terminal ellipsoid in that basis, laid out as Lq"),
        Field(r, "basis_column", (d("N", lay.N),
                                  Dim(f"{lay.NAME}_NX_PREDICTION * {lay.NAME}_NU", lay.nx * NU)),
              "condensing scratch: the blocks G^w_{k,m} of d x_k / d w of one stage k"),
    )


def workspace_bytes(lay: Layout) -> int:
    """sizeof of the layout (ints of 4 bytes, reals of their precision's size, each aligned
    to its size: x86-64 and Cortex-M alike); the C checks at compile time that it fits."""
    return workspace_layout(lay).aligned_size({lay.real: REAL_SIZES[lay.precision], "int": 4})


def api(lay: Layout) -> Api:
    """The public declarations of <name>.h (and of the cdef)."""
    n, N, r = lay.name, lay.NAME, lay.real
    d = _dims(lay)
    NUd = d("NU", NU)
    info = Struct(f"{n}_info", f"What one step did (filled by {n}_feedback and {n}_step).", (
        Field("int", "status", doc=f"the return value: a {N}_STATUS_* code"),
        Field("int", "qp_solves", doc="QP subproblems solved this step (linearizations)"),
        Field("int", "qp_iterations", doc="active-set iterations, summed over the subproblems"),
        Field("int", "multiplier_steps",
              doc="ellipsoid multiplier values tried after the first, summed"),
        Field("int", "work", doc="work units charged on the step's budget ([rti] max_work)"),
        Field("int", "qp_status", doc="status of the last subproblem's QCQP (c_runtime/qp/qp.h)"),
        Field(r, "eps", doc="terminal set radius of (33) for eta_d"),
        Field(r, "cost", doc="cost (11) of the last checked plan's rollout; NaN if none"),
        Field(r, "lam", doc="multiplier of the terminal ellipsoid in the last subproblem"),
        Field(r, "terminal_ratio", doc="(x_N-x_e)'S(x_N-x_e)/eps^2 of the last checked plan"),
        Field(r, "state_slack",
              doc="slack of the soft subproblem's state rows (units of the bounds); 0 if hard"),
        Field(r, "terminal_slack",
              doc="its terminal violation ||Lq z + cq||^2 - 1 (> 0), 0 if hard or met"),
        Field("int", "cost_decrease_failed",
              doc="1: the certified plan costs more than the shifted previous one"),
        *((Field(r, "disturbance", (NUd,),
                 doc="d_hat, N m: the estimate of the disturbance torque used this step"),
           Field("int", "disturbance_reset",
                 doc="1: the estimate was not finite and was reset to zero this step"))
          if lay.disturbance else ()),
        *((Field(r, "applied_torque", (NUd,),
                 doc="tau_hat, N m: the applied torque's estimate used this step (the lag)"),)
          if lay.lag else ()),
    ))
    workspace = Struct(f"{n}_workspace", (
        f"The controller's memory, owned by the caller (e.g. static), opaque: set up by "
        f"{n}_init, read and written by the functions below only."), (
        Field("unsigned char", "bytes", (d("WORKSPACE_BYTES", workspace_bytes(lay)),)),
        Field(r, "align_real", doc="aligns the block for the reals and ints inside"),
        Field("int", "align_int"),
    ), kind="union")
    status = shared_api.status_enum(n, N)
    ws_p = Parameter(f"{n}_workspace *", "ws")
    functions = (
        Function("int", f"{n}_init", (ws_p,),
                 "Sets up the workspace (a fresh closed loop). Returns 0, or\n"
                 f"{N}_STATUS_NULL_POINTER."),
        Function("int", f"{n}_prepare", (ws_p,),
                 "RTI preparation, before the state is measured: shifts the last plan (with\n"
                 "u_CTC for the last set point appended at its end), predicts the state from\n"
                 "the last sample and linearizes and condenses along the shifted plan.\n"
                 "Returns 0 or a negative status (nothing done)."),
        shared_api.sample_function(
            "feedback", n, N, r,
            "RTI feedback for the measured x = [phi, theta, psi, dphi, dtheta, dpsi]\n"
            "(rad, rad/s) and the set point eta_d (rad): the QP with the exact terminal\n"
            "ellipsoid, the nonlinear check of the plan, relinearizations while it is not\n"
            "certified, the fallback ladder. Writes the torque u (N m, |u_i| <= u_max_i)\n"
            "and, if info is not NULL, *info. Returns the status (0: certified plan, > 0:\n"
            "a fallback, < 0: bad input, u set to zero and the workspace unchanged)."),
        shared_api.sample_function(
            "step", n, N, r,
            f"One sample: {n}_prepare(ws) then {n}_feedback(ws, x, eta_d, u, info)."),
        *shared_api.utility_functions(n, r),
    )
    real_type = "float" if lay.precision == "float" else "double"
    return Api(typedefs=((real_type, r),), enums=(status,), structs=(info, workspace),
               functions=functions)


def cdef(config: Config, name: str, precision: str = "double") -> str:
    """The cffi cdef of the generated library: the declarations of <name>.h and the
    workspace's layout of <name>_internal.h (cast a <name>_workspace * to read it)."""
    lay = layout(config, check_name(name), _check_precision(precision))
    return api(lay).cdef() + workspace_layout(lay).cdef() + "\n"


def _check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise GenerateError(f"precision must be one of {', '.join(PRECISIONS)}, "
                            f"got {precision!r}")
    return precision


def model_functions(lay: Layout, model: Model, data: SubproblemData,
                    design: Design) -> list[CFunction]:
    """The stage functions, named <name>_model_<function>: the RK4 step with its Jacobians
    by forward sensitivities, its sines and cosines apart, the RK4 step alone, and the
    condensing products (stage_functions.py), the others as the model defines them."""
    p = f"{lay.name}_model_"
    kernels = {**stage_functions.condensing_kernels(model, data),
               **stage_functions.terminal_kernels(design.P, design.S, lay.lag)}
    angles, jacobians = stage_functions.rk4_with_angles(model, data.u_max)
    lag = ([CFunction(p + "terminal_weight", kernels["terminal_weight"]),
            CFunction(p + "terminal_map",
                      stage_functions.terminal_map_function(design.lag.inertia)),
            *(CFunction(p + name, kernels[name]) for name in stage_functions.BASIS_KERNELS)]
           if lay.lag else [])
    return [CFunction(p + "rk4_angles", angles), CFunction(p + "rk4_jacobians", jacobians),
            *(CFunction(p + name, kernels[name])
              for name in ("cost_to_go", "input_gain", "advance", "terminal", "affine_step",
                           "gradient_step", "input_gradient", "terminal_gradient",
                           "stage_cost", "terminal_cost", "terminal_measure")
              if name in kernels),  # the lag has no cost_to_go, input_gain
            *lag,
            CFunction(p + "rk4", stage_functions.rk4_step(model, data.u_max)),
            CFunction(p + "rate_constraint", model.rate_constraint),
            CFunction(p + "ctc", model.ctc),
            CFunction(p + "ctc_terms", model.ctc_terms),
            CFunction(p + "body_rates", model.body_rates),
            CFunction(p + "eta_dot_from_rates", model.eta_dot_from_rates)]


def public_constants(config: Config, design: Design,
                     lay: Layout) -> list[tuple[str, str, str]]:
    """(macro suffix, C value, comment) for <name>_config.h: the limits and figures a user
    of the controller reads (a firmware's checks and its plant: sample time, bounds,
    inertia). Everything else is the controller's own (internal_constants, constant_data).
    With a [disturbance] table, design.estimator must be set (estimator.with_estimator)."""
    data = SubproblemData.from_design(config, design)
    p = lay.precision
    lit = lambda v: c_literal(v, p)
    # The bounds of (4), (5) and (33) are rounded toward zero in float: the torque clip and
    # the certificate then hold for the configuration's bounds, not for ones 1 ulp larger.
    bound = lambda v: c_literal(v, p, toward_zero=True)
    N = lay.NAME
    return [
        ("SAMPLE_TIME", lit(config.controller.sample_time), "delta, s"),
        # One by one, for compile-time checks against a vehicle's own constants
        # (examples/crazyflie_app/src/vehicle_checks.h), and as initializers.
        *((f"U_MAX_{axis}", bound(value), f"torque bound (5) about the body's {axis} axis, N m")
          for axis, value in zip("XYZ", data.u_max)),
        ("U_MAX", f"{{{N}_U_MAX_X, {N}_U_MAX_Y, {N}_U_MAX_Z}}", "torque bounds (5), N m"),
        *((f"INERTIA_{axis}", lit(value), f"J_{axis.lower()}{axis.lower()}, kg m^2")
          for axis, value in zip("XYZ", config.vehicle.inertia)),
        ("INERTIA", f"{{{N}_INERTIA_X, {N}_INERTIA_Y, {N}_INERTIA_Z}}",
         "diagonal of J, kg m^2 (in the model)"),
        ("ANGLE_MAX", bound(data.angle_max), "phi_max of (4), rad"),
        ("RATE_MAX", bound(data.rate_max), "omega_max of (4), rad/s"),
        ("RATE_INPUT_MAX", lit(statuses.ABSURD_RATE_FACTOR * data.rate_max),
         "|x[3..5]| from here on are refused as absurd Euler rates (status ABSURD_RATE)"),
        *((("DISTURBANCE_MAX", c_initializer(design.estimator.bound, p, toward_zero=True),
            "d_max, N m: the clamp of the disturbance estimate (info.disturbance)"),)
          if lay.disturbance else ()),
        # With the lag a firmware carries the applied torque's estimate across its own delay
        # (examples/crazyflie_app: its Kbuild looks for this macro).
        *((("LAG_FACTOR",
            c_initializer(config.actuator.sample_factor(config.controller.sample_time), p),
            "a = exp(-delta / T) per axis: the applied torque's estimate (info.applied_torque) "
            "follows tau_hat <- a tau_hat + (1 - a) u"),) if lay.lag else ()),
    ]


def internal_constants(config: Config, design: Design,
                       lay: Layout) -> list[tuple[str, str, str]]:
    """(macro suffix, C value, comment) for <name>_internal.h: the scalars of the design and
    of the subproblem, which the controller's C uses as literals."""
    data = SubproblemData.from_design(config, design)
    p = lay.precision
    lit = lambda v: c_literal(v, p)
    bound = lambda v: c_literal(v, p, toward_zero=True)
    law = FallbackLaw.from_design(config, design)
    return [
        ("EPS_MAX", bound(design.eps_max), "eps_max of (20)"),
        ("EPS_RATE_BOUND", bound(design.eps_rate_bound),
         "omega_max / sqrt(1 + sin^2 phi_max), (33)"),
        ("STATE_TIGHTENING", lit(1.0 - data.state_backoff),
         "1 - state_backoff: the subproblem's state rows are +- this"),
        ("TERMINAL_RADIUS_FACTOR", lit(float(np.sqrt(1.0 - data.terminal_backoff))),
         "sqrt(1 - terminal_backoff): the subproblem's terminal radius is eps times this"),
        ("QCQP_TOLERANCE", lit(QCQP_TOLERANCE[p]), "relative band of the ellipsoid (qcqp.h)"),
        ("STATE_PENALTY", lit(data.state_penalty), "rho_s: price of the state-row slack"),
        ("TERMINAL_PENALTY", lit(data.terminal_penalty),
         "rho_t: cap of the ellipsoid multiplier in the soft subproblem"),
        ("SLACK_HESSIAN", lit(SLACK_HESSIAN), "quadratic weight of the slack"),
        ("KEPT_MULTIPLIER_MAX", lit(KEPT_MULTIPLIER_MAX),
         "a budget-stopped QP's working set is kept only with multipliers below this"),
        ("FALLBACK_ANGLE_MAX", bound(law.angle_max), "rad, the angle limit the fallback keeps"),
        ("FALLBACK_RATE_MAX", bound(law.rate_max), "rad/s, the body-rate limit it keeps"),
        ("FALLBACK_YAW_RATE_MAX", bound(law.yaw_rate_max),
         "rad/s, the yaw rate it keeps (its coupling into omega_x, omega_y)"),
    ]


def constant_data(config: Config, design: Design, lay: Layout,
                  basis=None) -> ConstantData:
    """The arrays of the design and of the subproblem, defined once in <name>_data.c as the
    members of <name>_data (declared in <name>_internal.h), for every C file that reads
    them (with a [disturbance] table, design.estimator must be set; with an [actuator]
    table, basis is the QP's change of variables, lag_basis.for_controller)."""
    data = SubproblemData.from_design(config, design)
    law = FallbackLaw.from_design(config, design)
    p, r, N = lay.precision, lay.real, lay.NAME
    d = _dims(lay)
    NUd, NXd = d("NU", NU), d("NX", NX)
    NXP = f"{N}_NX_PREDICTION" if lay.lag else f"{N}_NX"
    nu_nu = Dim(f"{N}_NU * {N}_NU", NU * NU)

    def real(name, dims, values, doc, toward_zero=False):
        values = np.asarray(values, dtype=float)
        size = int(np.prod([dim.value for dim in dims]))
        if values.size != size:
            raise GenerateError(f"internal: {name} has {values.size} values, not {size}")
        return Constant(Field(r, name, dims, doc),
                        c_initializer(values, p, toward_zero=toward_zero, continued=False))

    # Only what the C reads: the terminal weight is a model function with the lag
    # (model_terminal_weight), and R enters the gradient only through d_hat. In groups by
    # their readers, the fallback law's first: with this order the Cortex-M4F build keeps
    # the stack frames of the static arrays this data replaced (target-report).
    members = [
        real("gain_K", (Dim(f"{N}_NU * {N}_NX", NU * NX),), design.K,
             "K of (29), 3x6 row-major: the CTC law's gain"),
        real("fallback_acceleration", (NUd,), law.acceleration,
             "a_i, rad/s^2: the fallback law's braking acceleration, |mu_i| <= a_i",
             toward_zero=True),
        real("fallback_emergency_acceleration", (Dim("2", 2),), law.emergency,
             "rad/s^2, its roll and pitch braking outside its viable set", toward_zero=True),
        Constant(Field(r, "u_max", (NUd,), "torque bounds (5), N m"), f"{N}_U_MAX"),
        Constant(Field(r, "inertia", (NUd,), "diagonal of J, kg m^2"), f"{N}_INERTIA"),
        *((real("terminal_weight", (Dim(f"{N}_NX * {N}_NX", NX * NX),), data.P_over_delta,
                f"P / delta, the QP's terminal weight (P: {design.terminal_weight})"),)
          if not lay.lag else ()),
        real("terminal_factor_T", (Dim(f"{NXP} * {NXP}", lay.nx * lay.nx),), data.S_factor_T,
             "F' with S = F F' (lower Cholesky factor F of the terminal set's shape (30))"),
        real("input_hessian", (nu_nu,),
             2.0 * np.diag(data.u_max) @ data.R @ np.diag(data.u_max),
             "2 U R U, U = diag(u_max): the torque weight's part of each diagonal block of H"),
        real("state_slack_weights", (d("N", lay.N),), data.state_slack_weights,
             "the slack's weight in the state rows of stage k = 1..N: state_slack_decay^(k-1)"),
        Constant(Field("int", "qp_row_end", (d("NROWS", lay.nrows),),
                       "the hard QP's row extents: the rows of stage k are zero from column "
                       "NU k on"), _row_end_initializer(lay.N)),
    ]
    if lay.disturbance:
        members += [
            real("weight_R", (nu_nu,), data.R, "input weight of (11), 3x3"),
            real("observer_gain", (nu_nu,), design.estimator.gain,
                 "K_o, 3x3: d_hat += K_o (rate prediction error), N m per rad/s"),
            Constant(Field(r, "disturbance_max", (NUd,), "d_max, N m: the clamp of d_hat"),
                     f"{N}_DISTURBANCE_MAX"),
        ]
    if lay.lag:
        members += [
            Constant(Field(r, "lag_factor", (NUd,),
                           "a = exp(-delta / T) per axis: tau_hat <- a tau_hat + (1 - a) u"),
                     f"{N}_LAG_FACTOR"),
            real("stop_lag", (Dim("2", 2),), data.stop_lag,
                 "s, T of roll and pitch in the stop rows of stage N (subproblem.stop_row)"),
            real("stop_braking", (Dim("2", 2),), data.stop_braking,
                 "rad/s^2, the braking A of roll and pitch in the stop rows"),
            real("fallback_lag_mean_share", (NUd,), law.lag_mean_share,
                 "c = (T / delta)(1 - a): the mean applied torque over a sample is c tau_0 + "
                 "(1 - c) u (the fallback law's command, fallback_law.c)"),
            *_basis_members(real, basis, lay),
        ]
    return ConstantData(f"{lay.name}_constant_data", f"{lay.name}_data", (
        f"The configuration's arrays, written once ({lay.name}_data.c) and read by the "
        "controller's C (internal: it changes without notice)."), tuple(members))


def _basis_members(real, basis, lay: Layout) -> list:
    """With the lag, the QP's change of variables z = T w (problem/lag_basis.py): T with the
    soft QP's slack left as it is (stride SOFT_NZ), its two diagonals by stage, and the
    torque weight in w."""
    N, nz, soft = lay.NAME, lay.nz, lay.soft_nz
    T = np.eye(soft)
    T[:nz, :nz] = basis.T
    return [
        real("basis", (Dim(f"{N}_SOFT_NZ * {N}_SOFT_NZ", soft * soft),), T,
             "T of z = T w (block lower bidiagonal; the slack's entry 1), row-major"),
        real("basis_diagonal", (Dim(f"{N}_NZ", nz),), basis.diagonal,
             "T_mm per stage m and axis: w_m's weight in z_m"),
        real("basis_subdiagonal", (Dim(f"{N}_NZ - {N}_NU", nz - NU),), basis.subdiagonal,
             "T_{m+1,m} per stage m = 0..N-2 and axis: w_m's weight in z_{m+1}"),
        real("basis_input_hessian", (Dim(f"{N}_NZ * {N}_NZ", nz * nz),), basis.input_hessian,
             "T' blkdiag(2 U R U) T: the torque weight in w, row-major"),
    ]


def _row_end_initializer(N: int) -> str:
    """The hard QP's row extents (qp.h row_end), one stage per line: NU k for each of the
    ROWS_PER_STAGE rows of stage k = 1..N (condensing.c writes no other columns)."""
    stages = [", ".join([str(NU * k)] * ROWS_PER_STAGE) for k in range(1, N + 1)]
    return "{" + ",\n        ".join(stages) + "}"


def render(config: Config, name: str, precision: str, design: Design | None = None,
           model: Model | None = None) -> dict[str, str]:
    """The generated files (name -> text), the runtime copy excepted."""
    name, precision = check_name(name), _check_precision(precision)
    design = with_estimator(config, design or run_design(config), build_model)
    model = model or build_model(config, design)
    lay = layout(config, name, precision)
    declarations = api(lay)
    data = SubproblemData.from_design(config, design)
    functions = model_functions(lay, model, data, design)
    basis = lag_basis.for_controller(config, model, data) if lay.lag else None
    module: GeneratedModule = generate_module(f"{name}_model", functions, precision,
                                              small_angles=True)
    runtime_sources = [p.name for p in runtime_files(lay.disturbance) if p.suffix == ".c"]
    layout_struct = workspace_layout(lay)
    workspace_size = workspace_bytes(lay)
    context = {
        "name": name, "NAME": lay.NAME, "precision": precision, "real": lay.real,
        "version": __version__, "config_name": config.name,
        "sample_time_ms": f"{1000 * config.controller.sample_time:g}",
        "single": 1 if precision == "float" else 0,
        "real_type": "float" if precision == "float" else "double",
        "N": lay.N, "NX": NX, "NU": NU, "nz": lay.nz, "nrows": lay.nrows,
        "soft_nz": lay.soft_nz, "soft_rows": lay.soft_rows,
        "rows_per_stage": ROWS_PER_STAGE, "ellipsoid_rows": lay.nx,
        "max_linearizations": lay.max_linearizations,
        "input_delay_steps": config.controller.input_delay_steps,
        "qp_max_iterations": config.rti.qp_max_iterations,
        "multiplier_steps": config.rti.multiplier_steps,
        "max_work": work_budget.max_work(config),
        "work_linearization": work_budget.linearization_work(
            config.controller.horizon_steps, work_budget.state_dimension(config)),
        "solver_storage": lay.solver_storage, "initialized_mark": f"{INITIALIZED_MARK:#x}",
        "workspace_bytes": workspace_size,
        "public_constants": public_constants(config, design, lay),
        "internal_constants": internal_constants(config, design, lay),
        "data": constant_data(config, design, lay, basis),
        "api": declarations, "layout": layout_struct, "statuses": status_members(lay),
        "calls": model_calls(functions, f"{name}_model_"),
        "sources": [f"{name}_data.c", f"{name}_model.c", *runtime_sources],
        "runtime_prefix": f"{name}_rt_",
        "workspace_kib": f"{workspace_size / 1024:.0f}",
        "disturbance": lay.disturbance,
        "lag": lay.lag, "nx_prediction": lay.nx,
    }
    env = jinja.environment()
    rendered = lambda template: env.get_template(f"rti/{template}").render(context)
    files = [
        (f"{name}.h", rendered("controller.h.j2")),
        (f"{name}_config.h", rendered("config.h.j2")),
        (f"{name}_internal.h", rendered("internal.h.j2")),
        (f"{name}_data.c", rendered("data.c.j2")),
        (f"{name}_model.c", module.source),
        (f"{name}_model.h", module.header),
        (f"{name}_model_calls.h", rendered("model_calls.h.j2")),
        ("nmpc_rt_config.h", rendered("nmpc_rt_config.h.j2")),
        ("nmpc_rti_config.h", rendered("nmpc_rti_config.h.j2")),
        ("CMakeLists.txt", rendered("CMakeLists.txt.j2")),
        ("README.md", rendered("README.md.j2")),
    ]
    runtime = {p.name for p in runtime_files(lay.disturbance)}
    names = [file_name for file_name, _ in files]
    clash = sorted(runtime.intersection(names) | {n for n in names if names.count(n) > 1})
    if clash:
        raise GenerateError(f"invalid controller name {name!r}: its files would overwrite "
                            f"{', '.join(clash)} (of the runtime or of the controller)")
    return dict(files)


def check_no_actuator(config: Config) -> None:
    """The Ipopt backend's C does not carry the actuator lag (docs/method.md §12.5): refuse an
    [actuator] table rather than emit a controller that predicts without it."""
    if config.actuator is not None:
        raise GenerateError(
            f"{config.name}: an [actuator] table is not supported by the ipopt backend's C "
            "controller (the prediction state [eta, eta_dot, tau] runs in c-rti, python-rti "
            "and python-ipopt; docs/method.md §12.5)")


def write_files(out_dir: Path, files: dict[str, str], copies: list[Path]) -> list[Path]:
    """Write (replace) exactly these files into out_dir, created if needed."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GenerateError(f"cannot create the output directory {out_dir}: "
                            f"{exc.strerror}") from None
    written = []
    try:
        for file_name, text in files.items():
            path = out_dir / file_name
            path.write_text(text, encoding="utf-8", newline="\n")
            written.append(path)
        for source in copies:
            path = out_dir / source.name
            shutil.copyfile(source, path)
            written.append(path)
    except OSError as exc:
        raise GenerateError(f"cannot write into {out_dir}: {exc.strerror}") from None
    return written


def runtime_files(disturbance: bool = False) -> list[Path]:
    """The hand-written C copied into every controller: the .c and .h files of the
    RUNTIME_FOLDERS of c_runtime/ (the shared part, the QP runtime and the controller), and of
    DISTURBANCE_FOLDER with a [disturbance] table."""
    folders = RUNTIME_FOLDERS + ((DISTURBANCE_FOLDER,) if disturbance else ())
    return sorted((p for folder in folders for p in (c_runtime_dir() / folder).iterdir()
                   if p.is_file() and p.suffix in (".c", ".h")), key=lambda p: p.name)


def generate(config: Config, out_dir, name: str | None = None,
             precision: str = "double") -> list[Path]:
    """Generate the C controller into out_dir; returns the files written."""
    name = check_name(config.name if name is None else name)
    return write_files(Path(out_dir), render(config, name, precision),
                       runtime_files(config.disturbance is not None))
