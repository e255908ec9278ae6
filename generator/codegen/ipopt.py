"""The generated Ipopt backend: `generate(config, out_dir, name)`.

A C controller with the API of the SQP-RTI controller (<name>_init, <name>_step,
<name>_status_message, <name>_info, <name>_eta_dot_from_body_rates) plus <name>_free, that
solves the full NLP of ocp.py every sample with Ipopt's C interface (IpStdCInterface.h), the
algorithm of python-ipopt step for step: warm start from the shifted previous solution
(primal and dual), certification of the converged plan on the nonlinear rollout, the
fallback ladder. Double precision only (Ipopt's Number is double).

Writes into out_dir, and nothing else:
    <name>.h             public API: status codes, the info struct, the opaque workspace
                         (a sized storage block), the functions
    <name>_config.h      what a user reads: the <name>_real typedef (double), the dimensions
                         of the API, the size of the workspace, the limits and the figures
                         of info (CERTIFY_TOL, IPOPT_NOT_SOLVED)
    <name>_internal.h    for the controller's C and the tests only: the NLP's dimensions,
                         CasADi's work sizes, Ipopt's options, the workspace's layout, the
                         status messages and the declaration of the configuration's arrays
    <name>_data.c        those arrays (the NLP's bounds and sparsity, u_max), defined once
    <name>_nlp.c/.h      CasADi-generated: the NLP callbacks (objective, gradient,
                         constraints, their Jacobian, the Hessian of the Lagrangian) and the
                         plan helpers of ocp.py (pack, unpack, rollout, cost, margins, shift,
                         CTC rollout) and the model's sample step (the input delay's
                         prediction)
    <name>_nlp_calls.h   a typed call for each of those functions, from its signature
    nmpc_ipopt_config.h  binds the static C to this controller (prefixes, headers)
    nmpc_ipopt.h, *.c    c_runtime/ipopt/, copied verbatim: the controller's C (Ipopt's
                         callbacks, the warm start, the solve, the fallback ladder, the API)
    nmpc_controller.h    c_runtime/common/, copied verbatim: what it shares with the RTI
                         controller (names, input checks, status messages)
    CMakeLists.txt       a static library target <name>; finds Ipopt or stops with a message
    README.md            how to build and call it

Every number is computed here from the same Ocp as python-ipopt: the templates only lay out
numbers and names, and the C is in c_runtime/ipopt/. It compiles against Ipopt 3.11
(Debian's coinor-libipopt-dev) and 3.14 (which renamed the C types and made Bool a C99
bool); nmpc_ipopt.h picks the types from IpoptConfig.h.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from attitude_nmpc import __version__
from attitude_nmpc import statuses
from attitude_nmpc.codegen import jinja
from attitude_nmpc.codegen.c_declarations import (Api, Constant, ConstantData, Dim, EnumMember,
                                                  Field, Function, Parameter, Struct)
from attitude_nmpc.codegen import shared_api
from attitude_nmpc.codegen.casadi_c import _quiet_unused_parameters as quiet_unused_parameters
from attitude_nmpc.codegen.rti import (GenerateError, c_initializer, c_literal, check_name,
                                       check_no_actuator,
                                       write_files)
from attitude_nmpc.config import Config
from attitude_nmpc.problem.ipopt_options import NOT_SOLVED, ipopt_options
from attitude_nmpc.design.procedure import design as run_design
from attitude_nmpc.problem.model import NU, NX, build_model
from attitude_nmpc.problem.ocp import CERTIFY_TOL, NP, Ocp, build_ocp
from attitude_nmpc.resources import SHARED_FOLDER, c_runtime_dir

# ws->initialized holds this after <name>_init (as in the RTI controller).
INITIALIZED_MARK = 0x49504F50  # "IPOP"
# Ipopt reads bounds at or beyond +-1e19 (nlp_upper_bound_inf) as infinite.
IPOPT_INFINITY = 1e20
# info->ipopt_status when the OCP was not solved (eps <= 0: no terminal set).
IPOPT_NOT_SOLVED = 1000
# Derivatives are propagated one direction at a time through the stage function: the
# generated C holds one forward, one reverse and one forward-over-reverse copy of the stage
# (about 11 000 lines for any N) instead of a copy per direction (38 000 lines for N = 5).
MAX_NUM_DIR = 1

# This backend's own refusal of init, next to the bad-input codes of statuses.py.
SETUP_FAILED = statuses.Status(min(s.code for s in statuses.INPUT_ERRORS) - 1,
                               "IPOPT_SETUP_FAILED",
                               "Ipopt could not be set up (problem or option refused)")

# Ipopt's ApplicationReturnStatus (IpReturnCodes_inc.h), by the names CasADi reports.
IPOPT_RETURN_STATUS = {
    0: "Solve_Succeeded", 1: "Solved_To_Acceptable_Level", 2: "Infeasible_Problem_Detected",
    3: "Search_Direction_Becomes_Too_Small", 4: "Diverging_Iterates",
    5: "User_Requested_Stop", 6: "Feasible_Point_Found", -1: "Maximum_Iterations_Exceeded",
    -2: "Restoration_Failed", -3: "Error_In_Step_Computation", -4: "Maximum_CpuTime_Exceeded",
    -5: "Maximum_WallTime_Exceeded", -10: "Not_Enough_Degrees_Of_Freedom",
    -11: "Invalid_Problem_Definition", -12: "Invalid_Option", -13: "Invalid_Number_Detected",
    -100: "Unrecoverable_Exception", -101: "NonIpopt_Exception_Thrown",
    -102: "Insufficient_Memory", -199: "Internal_Error", IPOPT_NOT_SOLVED: NOT_SOLVED,
}


@dataclass(frozen=True)
class CasadiFunction:
    """A CasADi function emitted as the C function `name`."""

    name: str
    function: ca.Function


@dataclass(frozen=True)
class Layout:
    name: str
    NAME: str
    real: str
    N: int
    n_w: int
    n_g: int
    n_margins: int
    jac_rows: tuple[int, ...]  # Ipopt's triplets of the Jacobian of g, in CasADi's order
    jac_cols: tuple[int, ...]
    hess_rows: tuple[int, ...]  # of the lower triangle of the Hessian of the Lagrangian
    hess_cols: tuple[int, ...]
    sz_arg: int  # CasADi work sizes, the largest over the functions
    sz_res: int
    sz_iw: int
    sz_w: int


def _renamed(name: str, f: ca.Function) -> ca.Function:
    """f under a new name, its expression inlined (no wrapper call in the C), with dense
    outputs (the C side reads them as plain arrays)."""
    sym = ca.SX.sym if f.is_a("SXFunction") else ca.MX.sym
    inputs = [sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outputs = f.call(inputs, True, False)
    return ca.Function(name, inputs, [ca.densify(o) for o in outputs],
                       [f.name_in(i) for i in range(f.n_in())],
                       [f.name_out(i) for i in range(f.n_out())])


def nlp_callbacks(ocp: Ocp, prefix: str) -> list[CasadiFunction]:
    """Ipopt's callbacks as CasADi functions: f(w, p), its gradient, g(w, p), the Jacobian
    of g (sparse, CasADi's column-major nonzeros) and the lower triangle of the Hessian of
    sigma f + lam' g (sparse)."""
    w, p = ocp.nlp["x"], ocp.nlp["p"]
    sigma = ca.MX.sym("sigma")
    lam = ca.MX.sym("lam", ocp.n_g)
    options = {"max_num_dir": MAX_NUM_DIR}
    nlp = ca.Function("nlp", [w, p], [ocp.nlp["f"], ocp.nlp["g"]], ["w", "p"], ["f", "g"],
                      options)
    lagrangian = ca.Function("lagrangian", [w, p, sigma, lam],
                             [sigma * ocp.nlp["f"] + ca.dot(lam, ocp.nlp["g"])],
                             ["w", "p", "sigma", "lam"], ["lagrangian"], options)
    made = [
        nlp.factory(prefix + "f", ["w", "p"], ["f"]),
        nlp.factory(prefix + "grad_f", ["w", "p"], ["densify:grad:f:w"]),
        nlp.factory(prefix + "g", ["w", "p"], ["densify:g"]),
        nlp.factory(prefix + "jac_g", ["w", "p"], ["jac:g:w"]),
        lagrangian.factory(prefix + "hess_lagrangian", ["w", "p", "sigma", "lam"],
                           ["tril:hess:lagrangian:w:w"]),
    ]
    return [CasadiFunction(f.name(), f) for f in made]


def plan_helpers(ocp: Ocp, model, prefix: str) -> list[CasadiFunction]:
    """The plan functions of ocp.py (and the model's sample step, for the input delay, and
    its eta_dot conversion) for the C step."""
    pairs = [("plan_pack", ocp.pack_plan), ("plan_unpack", ocp.unpack_plan),
             ("plan_rollout", ocp.rollout), ("plan_cost", ocp.plan_cost),
             ("plan_margins", ocp.plan_margins), ("plan_shift", ocp.shift),
             ("plan_ctc", ocp.ctc_plan), ("terminal_radius", ocp.terminal_radius),
             ("predict", model.rk4), ("eta_dot_from_rates", model.eta_dot_from_rates)]
    return [CasadiFunction(prefix + short, _renamed(prefix + short, f)) for short, f in pairs]


def _triplets(sparsity: ca.Sparsity) -> tuple[tuple[int, ...], tuple[int, ...]]:
    return tuple(int(r) for r in sparsity.row()), tuple(int(c) for c in sparsity.get_col())


def layout(name: str, ocp: Ocp, functions: list[CasadiFunction]) -> Layout:
    by_name = {f.name: f.function for f in functions}
    jac = by_name[f"{name}_nlp_jac_g"].sparsity_out(0)
    hess = by_name[f"{name}_nlp_hess_lagrangian"].sparsity_out(0)
    jac_rows, jac_cols = _triplets(jac)
    hess_rows, hess_cols = _triplets(hess)
    if any(r < c for r, c in zip(hess_rows, hess_cols)):
        raise GenerateError("internal: the Hessian of the Lagrangian is not lower triangular")
    n_margins = int(ocp.plan_margins.sparsity_out(0).nnz())
    fs = [f.function for f in functions]
    return Layout(
        name=name, NAME=name.upper(), real=f"{name}_real", N=ocp.N, n_w=ocp.n_w, n_g=ocp.n_g,
        n_margins=n_margins, jac_rows=jac_rows, jac_cols=jac_cols, hess_rows=hess_rows,
        hess_cols=hess_cols, sz_arg=max(int(f.sz_arg()) for f in fs),
        sz_res=max(int(f.sz_res()) for f in fs), sz_iw=max(max(int(f.sz_iw()) for f in fs), 1),
        sz_w=max(int(f.sz_w()) for f in fs))


def status_members(lay: Layout) -> tuple[EnumMember, ...]:
    return shared_api.status_enum(lay.name, lay.NAME, (SETUP_FAILED,)).members


# Bytes and alignment of the layout's member types on an LP64 host, an upper bound for
# ILP32 (a pointer there is 4 bytes): <name>_workspace is sized from them, and api.c checks
# at compile time that the layout fits.
_POINTER_BYTES = 8
_REAL_BYTES = 8


def _padded_bytes(struct: Struct, sizes: dict[str, int]) -> int:
    """sizeof(struct) with every member aligned to its size (at most 8) and the end to 8."""
    offset = 0
    for f in struct.fields:
        size = _POINTER_BYTES if f.ctype.endswith("*") else sizes[f.ctype]
        align = min(size, 8)
        offset = -(-offset // align) * align + size * f.elements
    return -(-offset // 8) * 8


def internal_structs(lay: Layout) -> tuple[Struct, Struct]:
    """The layout of the opaque workspace (<name>_internal.h): CasADi's work arrays, and the
    controller's memory."""
    n, N, r = lay.name, lay.NAME, lay.real

    def d(macro: str, value: int) -> Dim:
        return Dim(f"{N}_{macro}", value)

    NWd, NGd = d("NW", lay.n_w), d("NG", lay.n_g)
    NPd, NMd = d("NP", NP), d("NMARGINS", lay.n_margins)
    # Plans are flat, stage after stage, as CasADi's functions take them.
    plan_u = Dim(f"{N}_N * {N}_NU", lay.N * NU)
    plan_x = Dim(f"({N}_N + 1) * {N}_NX", (lay.N + 1) * NX)
    casadi_work = Struct(f"{n}_casadi_work", "The work arrays of CasADi's functions.", (
        Field("const " + r + " *", "arg", (d("SZ_ARG", lay.sz_arg),), "their inputs"),
        Field(r + " *", "res", (d("SZ_RES", lay.sz_res),), "their outputs"),
        Field("int", "iw", (d("SZ_IW", lay.sz_iw),), ""),
        Field(r, "w", (d("SZ_W", lay.sz_w),), ""),
    ))
    memory = Struct(f"{n}_workspace_layout", f"What {n}_workspace holds.", (
        Field("int", "initialized", doc=f"{N}_INITIALIZED_MARK once <name>_init has run"),
        Field("void *", "problem", doc="Ipopt's IpoptProblem, made by <name>_init, freed by "
                                        "<name>_free"),
        Field("int", "has_plan", doc="plan_u/plan_x hold the plan applied last sample"),
        Field(r, "plan_u", (plan_u,), "its torques u_0..u_{N-1}, N m"),
        Field(r, "plan_x", (plan_x,), "its predicted states x_0..x_N"),
        Field(r, "plan_eta_d", (Dim("3", 3),), "the set point it was made for"),
        Field("int", "has_multipliers", doc="the multipliers below are last sample's"),
        Field(r, "lam_g", (NGd,), "Ipopt's constraint multipliers"),
        Field(r, "z_l", (NWd,), "Ipopt's lower bound multipliers"),
        Field(r, "z_u", (NWd,), "Ipopt's upper bound multipliers"),
        Field(r, "w", (NWd,), "Ipopt's variables (scaled plan, see ocp.py)"),
        Field(r, "p", (NPd,), "NLP parameters [x0, eta_d, eps]"),
        Field(r, "guess_u", (plan_u,), "initial guess: the shifted plan or the CTC rollout"),
        Field(r, "guess_x", (plan_x,), ""),
        Field(r, "solution_u", (plan_u,), "Ipopt's torques, clipped to the bounds"),
        Field(r, "solution_x", (plan_x,), "Ipopt's states"),
        Field(r, "margins", (NMd,), "constraint margins of the solution's rollout"),
        Field(r, "objective", doc="Ipopt's final objective (scaled cost)"),
        Field("int", "iterations", doc="Ipopt iterations of the last solve"),
        Field(r, "in_flight", (Dim(f"{N}_NU", NU),),
              "with INPUT_DELAY_STEPS = 1: the torque commanded last sample, N m"),
        Field(casadi_work.name, "casadi", doc="CasADi's work arrays"),
    ))
    return casadi_work, memory


def workspace_doubles(lay: Layout) -> int:
    """Doubles of the public storage block: the layout's padded size."""
    casadi_work, memory = internal_structs(lay)
    sizes = {"int": 4, lay.real: _REAL_BYTES}
    sizes[casadi_work.name] = _padded_bytes(casadi_work, sizes)
    return _padded_bytes(memory, sizes) // 8


def api(lay: Layout) -> Api:
    """The public declarations of <name>.h (and of the cdef)."""
    n, N, r = lay.name, lay.NAME, lay.real
    info = Struct(f"{n}_info", "What one step did (filled by <name>_step).", (
        Field("int", "status", doc="the return value: a <NAME>_STATUS_* code"),
        Field("int", "nlp_iterations", doc="Ipopt iterations of this step's NLP solve"),
        Field("int", "nlp_solves", doc="NLP solves this step: 1, or 0 when eps <= 0"),
        Field("int", "ipopt_status",
              doc=f"Ipopt's ApplicationReturnStatus, {N}_IPOPT_NOT_SOLVED if not solved"),
        Field(r, "eps", doc="terminal set radius of (33) for eta_d"),
        Field(r, "cost", doc="cost (11) of the applied plan's rollout from x"),
        Field(r, "max_margin",
              doc="largest relative constraint margin of the solution's rollout (<= "
                  f"{N}_CERTIFY_TOL: certified); NaN if not checked"),
    ))
    workspace = Struct(f"{n}_workspace", (
        "The controller's memory, owned by the caller (e.g. static, or zeroed before the "
        "first <name>_init): an opaque block, aligned as a double, whose layout is internal "
        "to the controller."), (
        Field("double", "storage", (Dim(f"{N}_WORKSPACE_DOUBLES", workspace_doubles(lay)),)),
    ))
    status = shared_api.status_enum(n, N, (SETUP_FAILED,))
    ws_p = Parameter(f"{n}_workspace *", "ws")
    functions = (
        Function("int", f"{n}_init", (ws_p,),
                 "Sets up Ipopt (once per workspace: its problem object is kept) and starts a\n"
                 "fresh closed loop. The workspace must be zeroed before its first init\n"
                 f"(static storage is). Returns 0, {N}_STATUS_NULL_POINTER or\n"
                 f"{N}_STATUS_IPOPT_SETUP_FAILED."),
        shared_api.sample_function(
            "step", n, N, r,
            "One sample for the measured x = [phi, theta, psi, dphi, dtheta, dpsi] (rad,\n"
            "rad/s) and the set point eta_d (rad): the OCP (11)-(12) solved by Ipopt,\n"
            "warm-started from the shifted previous solution, the nonlinear check of the\n"
            "plan, the fallback ladder. Writes the torque u (N m, |u_i| <= u_max_i) and,\n"
            "if info is not NULL, *info. Returns the status (0: certified plan, > 0: a\n"
            "fallback, < 0: bad input, u set to zero and the workspace unchanged; bad\n"
            f"input includes |phi_d| or |theta_d| not below {N}_ANGLE_MAX and an Euler\n"
            f"rate |x[3..5]| not below {N}_RATE_INPUT_MAX)."),
        Function("void", f"{n}_free", (ws_p,),
                 "Releases Ipopt's problem object; init sets the workspace up again."),
        *shared_api.utility_functions(n, r),
    )
    return Api(typedefs=(("double", r),), enums=(status,), structs=(info, workspace),
               functions=functions)


def _ipopt_options(config: Config) -> list[tuple[str, str, str]]:
    """(kind, option name, C value) for every option of python-ipopt; the kind is the
    argument of <name>_internal.h's X-macro that adds it (nlp_callbacks.c)."""
    options = []
    for key, value in ipopt_options(config).items():
        if type(value) is str:
            options.append(("STRING", key, '"' + value + '"'))
        elif type(value) is int:
            options.append(("INT", key, str(value)))
        elif type(value) is float:
            options.append(("NUMBER", key, c_literal(value, "double")))
        else:
            raise GenerateError(f"internal: Ipopt option {key} = {value!r} has no C form")
    return options


def _bounds(values) -> str:
    finite = np.clip(np.asarray(values, dtype=float), -IPOPT_INFINITY, IPOPT_INFINITY)
    return c_initializer(finite, "double", continued=False)


def _int_initializer(values, per_line: int = 16) -> str:
    """A brace initializer of ints for a member of a C initializer."""
    flat = [str(int(v)) for v in values]
    rows = [", ".join(flat[i:i + per_line]) for i in range(0, len(flat), per_line)]
    return "{" + ",\n        ".join(rows) + "}"


def constant_data(lay: Layout, ocp: Ocp) -> ConstantData:
    """The NLP's bounds and sparsity and the torque bounds, defined once in <name>_data.c as
    the members of <name>_data (declared in <name>_internal.h)."""
    N, r = lay.NAME, lay.real
    NWd, NGd = Dim(f"{N}_NW", lay.n_w), Dim(f"{N}_NG", lay.n_g)
    jac, hess = Dim(f"{N}_JAC_NNZ", len(lay.jac_rows)), Dim(f"{N}_HESS_NNZ", len(lay.hess_rows))
    bound = f"(ocp.py; +-{c_literal(IPOPT_INFINITY, 'double')} is Ipopt's infinity)"
    triplets = "of CasADi's nonzeros (C indexing)"
    return ConstantData(f"{lay.name}_constant_data", f"{lay.name}_data", (
        f"The configuration's arrays, written once ({lay.name}_data.c) and read by the "
        "controller's C (internal: it changes without notice)."), (
        Constant(Field(r, "u_max", (Dim(f"{N}_NU", NU),), "torque bounds (5), N m"),
                 f"{N}_U_MAX"),
        Constant(Field(r, "lower_w", (NWd,), f"lower bounds of the NLP's variables {bound}"),
                 _bounds(ocp.lbw)),
        Constant(Field(r, "upper_w", (NWd,), "their upper bounds"), _bounds(ocp.ubw)),
        Constant(Field(r, "lower_g", (NGd,), "lower bounds of its constraints"),
                 _bounds(ocp.lbg)),
        Constant(Field(r, "upper_g", (NGd,), "their upper bounds"), _bounds(ocp.ubg)),
        Constant(Field("int", "jacobian_row", (jac,), "Ipopt's triplets of the constraint "
                       f"Jacobian, in the order {triplets}"), _int_initializer(lay.jac_rows)),
        Constant(Field("int", "jacobian_col", (jac,), ""), _int_initializer(lay.jac_cols)),
        Constant(Field("int", "hessian_row", (hess,), "of the lower triangle of the Hessian "
                       f"of the Lagrangian, in the order {triplets}"),
                 _int_initializer(lay.hess_rows)),
        Constant(Field("int", "hessian_col", (hess,), ""), _int_initializer(lay.hess_cols)),
    ))


def _casadi_module(module: str, functions: list[CasadiFunction]) -> tuple[str, str]:
    """(<module>.c, <module>.h) from CasADi, internal symbols prefixed <module>_casadi_."""
    generator = ca.CodeGenerator(f"{module}.c", {
        "with_header": True, "casadi_real": "double", "casadi_int": "int",
        "prefix": f"{module}_casadi_", "with_export": False})
    for item in functions:
        generator.add(item.function)
    with tempfile.TemporaryDirectory(prefix="attitude_nmpc_casadi_") as tmp:
        generator.generate(tmp + "/")
        source = (Path(tmp) / f"{module}.c").read_text(encoding="utf-8")
        header = (Path(tmp) / f"{module}.h").read_text(encoding="utf-8")
    return quiet_unused_parameters(source), header


@dataclass(frozen=True)
class CallParameter:
    name: str
    size: int  # nonzeros


@dataclass(frozen=True)
class Call:
    """The typed wrapper <controller>_call_<short> of the CasADi function `name`."""

    name: str
    wrapper: str
    inputs: tuple[CallParameter, ...]
    outputs: tuple[CallParameter, ...]


def calls(name: str, functions: list[CasadiFunction]) -> list[Call]:
    """The wrappers of <name>_nlp_calls.h, from the functions' signatures."""
    made = []
    for item in functions:
        f = item.function
        inputs = tuple(CallParameter(f.name_in(i), int(f.sparsity_in(i).nnz()))
                       for i in range(f.n_in()))
        outputs = tuple(CallParameter(f.name_out(i), int(f.sparsity_out(i).nnz()))
                        for i in range(f.n_out()))
        names = [p.name for p in inputs + outputs]
        if len(set(names)) != len(names) or "work" in names:
            raise GenerateError(f"internal: {item.name} has clashing argument names {names}")
        made.append(Call(item.name, f"{name}_call_{item.name[len(name) + 1:]}", inputs,
                         outputs))
    return made


def runtime_files() -> list[Path]:
    """The Ipopt backend's hand-written C, copied into every such controller: the .c and .h
    files of c_runtime/ipopt/ and of the part shared with the RTI backend."""
    folders = (c_runtime_dir() / "ipopt", c_runtime_dir() / SHARED_FOLDER)
    return sorted((p for folder in folders for p in folder.iterdir()
                   if p.is_file() and p.suffix in (".c", ".h")), key=lambda p: p.name)


@dataclass(frozen=True)
class Generated:
    files: dict[str, str]  # file name -> text (the runtime's copies included)
    layout: Layout
    api: Api
    internal: tuple[Struct, ...]  # the workspace's layout

    def cdef(self) -> str:
        """cffi's declarations: the public API and the workspace's layout (for the tests
        and the lockstep, which read it through a cast)."""
        return self.api.cdef() + "\n".join(s.cdef() for s in self.internal) + "\n"


def build(config: Config, name: str) -> Generated:
    """The generated files and their description (no file is written)."""
    name = check_name(name)
    design = run_design(config)
    model = build_model(config, design)
    ocp = build_ocp(config, design, model)
    callbacks = nlp_callbacks(ocp, f"{name}_nlp_")
    helpers = plan_helpers(ocp, model, f"{name}_")
    functions = callbacks + helpers
    lay = layout(name, ocp, functions)
    declarations = api(lay)
    internal = internal_structs(lay)
    source, header = _casadi_module(f"{name}_nlp", functions)
    cons = config.constraints
    runtime = runtime_files()
    sources = sorted([f"{name}_data.c", f"{name}_nlp.c",
                      *(p.name for p in runtime if p.suffix == ".c")])
    eta_dot = f"{name}_eta_dot_from_rates"  # called by api.c directly, without a workspace
    context = {
        "name": name, "NAME": lay.NAME, "real": lay.real, "version": __version__,
        "config_name": config.name, "N": lay.N, "NX": NX, "NU": NU, "NP": NP,
        "n_w": lay.n_w, "n_g": lay.n_g, "n_margins": lay.n_margins,
        "stage_w": ocp.n_w // ocp.N, "stage_g": (ocp.n_g - 1) // ocp.N,
        "jac_nnz": len(lay.jac_rows), "hess_nnz": len(lay.hess_rows),
        "data": constant_data(lay, ocp),
        "sz_arg": lay.sz_arg, "sz_res": lay.sz_res, "sz_iw": lay.sz_iw, "sz_w": lay.sz_w,
        "workspace_doubles": workspace_doubles(lay),
        "u_max": c_initializer(cons.torque_max, "double"),
        "angle_max": c_literal(cons.angle_max, "double"),
        "rate_input_max": c_literal(statuses.ABSURD_RATE_FACTOR * cons.rate_max, "double"),
        "certify_tol": c_literal(CERTIFY_TOL, "double"),
        "sample_time": c_literal(config.controller.sample_time, "double"),
        "input_delay_steps": config.controller.input_delay_steps,
        "sample_time_ms": f"{1000 * config.controller.sample_time:g}",
        "not_solved": IPOPT_NOT_SOLVED, "initialized_mark": f"{INITIALIZED_MARK:#x}",
        "options": _ipopt_options(config), "api": declarations, "internal": internal,
        "casadi_work": internal[0].name,
        "calls": [c for c in calls(name, functions) if c.name != eta_dot],
        "statuses": status_members(lay), "sources": sources,
        "tol": config.ipopt.tol, "max_iter": config.ipopt.max_iter,
    }
    env = jinja.environment()
    rendered = {
        f"{name}.h": "controller.h.j2", f"{name}_config.h": "config.h.j2",
        f"{name}_internal.h": "internal.h.j2", f"{name}_data.c": "data.c.j2",
        f"{name}_nlp_calls.h": "nlp_calls.h.j2",
        "nmpc_ipopt_config.h": "nmpc_ipopt_config.h.j2", "CMakeLists.txt": "CMakeLists.txt.j2",
        "README.md": "README.md.j2",
    }
    files = {file_name: env.get_template("ipopt/" + template).render(context)
             for file_name, template in rendered.items()}
    files[f"{name}_nlp.c"] = source
    files[f"{name}_nlp.h"] = header
    files.update({p.name: p.read_text(encoding="utf-8") for p in runtime})
    return Generated(files=files, layout=lay, api=declarations, internal=internal)


def check_precision(precision: str) -> str:
    if precision != "double":
        raise GenerateError("the ipopt backend generates double precision only")
    return precision


def cdef(config: Config, name: str, precision: str = "double") -> str:
    """The cffi cdef of the generated library: <name>.h's declarations and the layout."""
    check_precision(precision)
    return build(config, name).cdef()


def generate(config: Config, out_dir, name: str | None = None,
             precision: str = "double") -> list[Path]:
    """Generate the Ipopt C controller into out_dir; returns the files written."""
    check_precision(precision)
    name = check_name(config.name if name is None else name)
    check_no_actuator(config)
    return write_files(Path(out_dir), build(config, name).files, [])
