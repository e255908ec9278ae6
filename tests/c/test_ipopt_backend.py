"""The generated Ipopt backend (codegen/ipopt.py, c_runtime/ipopt/): the files, the quality
gates (strict builds against Ipopt 3.11 and 3.14, symbols, determinism, prefixing, CMake, a
program that includes only <name>.h), the C API's answers to bad input (the RTI controller's
refusals, shared with python-ipopt), lockstep with python-ipopt on the start of `paper` (also
with the input delay) and (slow) on all of it, on the fallbacks, and the verify and bench
commands on a few steps."""
import shutil
import subprocess

import numpy as np
import pytest

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import ipopt as codegen_ipopt
from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc import statuses
from attitude_nmpc.verify.bench_ipopt import bench, report
from attitude_nmpc.cli import main
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_ipopt import CIpoptController
from attitude_nmpc.controllers.base import InputRefused
from attitude_nmpc.controllers.python_ipopt import PythonIpoptController, input_status
from attitude_nmpc.problem.ipopt_options import CONVERGED
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import build_model
from attitude_nmpc.problem.ocp import build_ocp
from attitude_nmpc.build.ipopt import IpoptNotFound, casadi_ipopt, system_ipopt
from attitude_nmpc.resources import SHARED_FOLDER, templates_dir
from attitude_nmpc.simulation.scenarios import paper
from attitude_nmpc.verify.lockstep_ipopt import TOLERANCE, lockstep

from helpers.paths import PAPER_TOML
from helpers.public_headers import IPOPT_PUBLIC, leaks

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

CONFIG = load_config(PAPER_TOML)
NAME = "paper_quad"
U_MAX = np.array(CONFIG.constraints.torque_max)
RUNTIME = {p.name for p in codegen_ipopt.runtime_files()}
FILES = {f"{NAME}.h", f"{NAME}_config.h", f"{NAME}_internal.h", f"{NAME}_data.c", f"{NAME}_nlp.c",
         f"{NAME}_nlp.h", f"{NAME}_nlp_calls.h", "nmpc_ipopt_config.h", "CMakeLists.txt",
         "README.md"} | RUNTIME
CODE = {s.c_name: s.code for s in statuses.INPUT_ERRORS}  # the refusals, by name
# Symbols the generated objects may not need (Ipopt itself allocates and may print: it is
# a library the user links, not generated code).
FORBIDDEN = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "sprintf", "puts",
             "fputs", "putchar", "fopen", "fwrite", "exit", "_exit", "abort"}
IPOPT_API = {"CreateIpoptProblem", "FreeIpoptProblem", "AddIpoptStrOption",
             "AddIpoptNumOption", "AddIpoptIntOption", "SetIntermediateCallback", "IpoptSolve"}
# libm, and the libc memory copies the compiler makes of loops.
LIBC = {"sin", "cos", "tan", "sincos", "sqrt", "fabs", "fmin", "fmax", "memset", "memcpy",
        "memmove"}


def defined_globals(nm_lines):
    """The external symbols an object defines (nm: upper-case kinds other than U)."""
    return [line.split()[-1] for line in nm_lines
            if line.split()[-2].isupper() and line.split()[-2] != "U"]


def installations():
    found = [pytest.param(system_ipopt, id="system")]
    try:
        casadi_ipopt()
        found.append(pytest.param(casadi_ipopt, id="casadi"))
    except IpoptNotFound:
        pass
    return found


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen_ipopt")
    written = codegen_ipopt.generate(CONFIG, out, NAME)
    return out, written


@pytest.fixture(scope="module")
def c_controller(build_root):
    controller = CIpoptController(CONFIG, build_root=build_root)
    yield controller
    controller.close()


@pytest.fixture(scope="module")
def python_controller():
    return PythonIpoptController(CONFIG)


def test_generate_writes_exactly_the_documented_files_deterministically(generated,
                                                                        tmp_path):
    out, written = generated
    assert {p.name for p in written} == FILES
    assert {p.name for p in out.iterdir()} == FILES
    again = codegen_ipopt.generate(CONFIG, tmp_path, NAME)
    for path in again:
        assert path.read_bytes() == (out / path.name).read_bytes(), path.name


def test_each_backend_copies_only_its_own_runtime():
    """The Ipopt backend's C is c_runtime/ipopt/ and the shared c_runtime/common/ verbatim,
    and nothing of the QP runtime; the RTI backend gets the shared part and none of the
    rest."""
    ipopt = codegen_ipopt.runtime_files()
    assert {p.suffix for p in ipopt} == {".c", ".h"} and len(ipopt) >= 6
    assert {p.parent.name for p in ipopt} == {"ipopt", SHARED_FOLDER}
    files = codegen_ipopt.build(CONFIG, NAME).files
    for path in ipopt:
        assert files[path.name] == path.read_text(encoding="utf-8")
    rti = codegen_rti.runtime_files()
    shared = {p.resolve() for p in rti} & {p.resolve() for p in ipopt}
    assert shared and {p.parent.name for p in shared} == {SHARED_FOLDER}
    assert shared == {p.resolve() for p in ipopt if p.parent.name == SHARED_FOLDER}
    # (both backends have an api.c: the names may meet, the contents may not)
    assert not [p.name for p in rti if p.resolve() not in shared
                and files.get(p.name) == p.read_text(encoding="utf-8")]


def test_templates_stay_short():
    """The controller's C is in c_runtime/ipopt/: the backend's templates lay out data, each
    in at most 250 lines."""
    lengths = {t.name: t.read_text(encoding="utf-8").count("\n")
               for t in (templates_dir() / "ipopt").iterdir()}
    assert "controller.c.j2" not in lengths
    assert max(lengths.values()) <= 250, lengths


def test_the_nlp_callbacks_are_horizon_independent_code():
    """One stage function looped over the horizon: the generated NLP file barely grows
    with N (the MX wrappers hold a few lines per stage), unlike unrolled code."""
    lines = {N: codegen_ipopt.build(CONFIG.with_changes(horizon_steps=N), NAME)
             .files[f"{NAME}_nlp.c"].count("\n") for N in (5, 20)}
    assert lines[20] < 1.3 * lines[5]
    assert lines[5] < 20000


def test_callbacks_are_the_derivatives_of_the_nlp():
    """The functions the C hands to Ipopt, against central differences of f and g at a
    random point: the gradient, the Jacobian (scattered from its triplets, as Ipopt reads
    them) and the lower triangle of the Hessian of sigma f + lam' g. With h = 1e-6 on O(1)
    scaled variables, the differences have rounding errors of ~1e-16 * |value| / h, 1e-8
    for values up to 100, and truncation errors of ~h^2: hence atol 1e-8 on the first
    derivatives and 1e-6 on the Hessian (differences of the gradient, two roundings)."""
    design_ = design(CONFIG)
    ocp = build_ocp(CONFIG, design_, build_model(CONFIG, design_))
    f, grad, g, jac, hess = (c.function for c in codegen_ipopt.nlp_callbacks(ocp, "t_"))
    rng = np.random.default_rng(2)
    w = rng.uniform(-0.5, 0.5, ocp.n_w)
    p = ocp.parameters(rng.uniform(-0.05, 0.05, 6), [0.01, -0.02, 0.1], 0.05)
    sigma, lam = 0.7, rng.normal(size=ocp.n_g)
    h = 1e-6
    value = lambda fn, v: np.array(fn(v, p)).ravel()
    dense = lambda sp, values: _scatter(sp, np.array(values).ravel())
    J = dense(jac.sparsity_out(0), jac(w, p).nonzeros())
    H = dense(hess.sparsity_out(0), hess(w, p, sigma, lam).nonzeros())
    grad_lagrangian = lambda v: sigma * value(grad, v) + dense(
        jac.sparsity_out(0), jac(v, p).nonzeros()).T @ lam
    for i in range(ocp.n_w):
        e = np.zeros(ocp.n_w)
        e[i] = h
        df = (value(f, w + e) - value(f, w - e)) / (2 * h)
        assert value(grad, w)[i] == pytest.approx(df[0], rel=1e-6, abs=1e-8)
        np.testing.assert_allclose(J[:, i], (value(g, w + e) - value(g, w - e)) / (2 * h),
                                   rtol=1e-6, atol=1e-8)
        column = (grad_lagrangian(w + e) - grad_lagrangian(w - e)) / (2 * h)
        np.testing.assert_allclose(H[i:, i], column[i:], rtol=1e-6, atol=1e-6)
    assert np.all(np.triu(H, 1) == 0)


def _scatter(sparsity, values):
    dense = np.zeros(sparsity.shape)
    dense[np.array(sparsity.row()), np.array(sparsity.get_col())] = values
    return dense


@pytest.mark.parametrize("installation", installations())
def test_builds_warning_free_against_ipopt(generated, tmp_path, installation):
    """Every .c alone with -std=c99 -Wall -Wextra -Wpedantic -Wdouble-promotion -Werror,
    against the headers of Debian's Ipopt 3.11 and of CasADi's 3.14 (new C types)."""
    out, _ = generated
    ipopt = installation()
    undefined, defined = set(), set()
    for c_file in cbuild.sources(out):
        obj = tmp_path / (c_file.stem + ".o")
        done = subprocess.run([*cbuild.compiler(), *cbuild.STRICT_FLAGS, "-O2",
                               *ipopt.flags[:1], f"-I{out}", "-c", str(c_file), "-o",
                               str(obj)], capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr
        assert done.stderr == ""
        table = subprocess.run(["nm", str(obj)], capture_output=True, text=True,
                               check=True).stdout.splitlines()
        for line in table:
            kind, symbol = line.split()[-2:]
            (undefined if kind == "U" else defined).add(symbol)
        assert all(s.startswith(NAME) for s in defined_globals(table)), c_file.name
    undefined -= defined
    assert not undefined & FORBIDDEN
    assert undefined <= IPOPT_API | LIBC, undefined - IPOPT_API - LIBC


@pytest.mark.parametrize("installation", installations())
def test_lockstep_with_python_ipopt_on_the_start_of_the_paper_scenario(build_root,
                                                                        installation):
    """60 steps of `paper` (the start, with the largest set-point changes): the same
    measured state to both. The two solve the same NLP from the same guess with the same
    options, so the torques agree far below the tolerance (measured: ~1e-15 u_max)."""
    report = lockstep(CONFIG, 60, ipopt=installation(), build_root=build_root)
    assert report.python_converged == report.c_converged == report.both_converged == 60
    assert report.status_equal == 60
    assert report.passed and report.max_difference <= TOLERANCE


def test_lockstep_with_python_ipopt_with_the_input_delay(build_root):
    """input_delay_steps = 1 (the C predicts over the delay with its generated RK4 step, as
    python-ipopt with model.rk4): all of `paper` on the plant with the delay, every step
    converged in both, identical statuses, the torques within the tolerance (measured:
    4e-15 u_max). The whole scenario, because the lockstep must give the C the torque in
    flight the plant gets: with its own, the two parted beyond the tolerance from step 310 on
    (1.0e-6 u_max, growing with every step, 1.35 u_max at the worst)."""
    config = CONFIG.with_changes(input_delay_steps=1)
    steps = paper(config).length
    report = lockstep(config, ipopt=system_ipopt(), build_root=build_root)
    assert report.python_converged == report.c_converged == report.both_converged == steps
    assert report.status_equal == steps
    assert report.passed and report.max_difference <= TOLERANCE


@pytest.mark.slow
def test_lockstep_with_python_ipopt_on_the_whole_paper_scenario(build_root):
    """All 1500 steps of `paper` against the system's Ipopt (what `attitude-nmpc verify
    --backend ipopt` runs): every step converged in both, identical statuses, and the torques
    within rounding (measured: 6.7e-15 u_max) of python-ipopt's."""
    steps = paper(CONFIG).length
    report = lockstep(CONFIG, ipopt=system_ipopt(), build_root=build_root)
    assert report.steps == steps == 1500
    assert report.python_converged == report.c_converged == report.both_converged == steps
    assert report.status_equal == steps and not report.status_mismatches
    assert report.passed and report.max_difference <= TOLERANCE


def run_both(c_controller, python_controller, states_and_setpoints):
    c_controller.reset()
    python_controller.reset()
    results = []
    for x, eta_d in states_and_setpoints:
        results.append((python_controller.step(x, eta_d), c_controller.step(x, eta_d)))
    return results


def assert_same_step(py, c):
    assert c.status == py.status
    assert c.solves == py.solves
    assert c.details["ipopt_status"] == py.details["ipopt_status"]
    if py.details["ipopt_status"] in CONVERGED:
        # The same iterations to a solution; on an infeasible OCP the counts differ (the
        # case below: 92 in python-ipopt, 114 in C with Ipopt 3.11, 93 with Ipopt 3.14).
        assert c.details["ipopt_iterations"] == py.details["ipopt_iterations"]
    # Equal algorithms on equal data: rounding of the derivatives only (see verify_ipopt).
    np.testing.assert_allclose(c.u, py.u, rtol=0, atol=TOLERANCE * U_MAX.max())
    assert c.eps == py.eps
    assert c.details["cost"] == pytest.approx(py.details["cost"], rel=1e-6, abs=1e-15)
    assert np.all(np.abs(c.u) <= U_MAX) and np.all(np.isfinite(c.u))


def test_fallbacks_match_python_ipopt(c_controller, python_controller):
    """The ladder of python_ipopt: a certified step, a failed solve with the same set point
    (the previous plan shifted), a failed solve after a set-point change (the CTC law)."""
    eta_d = np.array([0.02, 0.0, 0.0])
    disturbed = np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0])
    steps = [(np.zeros(6), eta_d), (disturbed, eta_d), (disturbed, eta_d + [0, 0, 0.01])]
    results = run_both(c_controller, python_controller, steps)
    assert [c.status for _, c in results] == [statuses.CERTIFIED, statuses.FALLBACK_SHIFTED,
                                              statuses.FALLBACK_LAW]
    for py, c in results:
        assert_same_step(py, c)
        assert c.solves == 1 and c.details["ipopt_iterations"] > 0
    assert results[0][1].details["ipopt_status"] in CONVERGED
    assert results[1][1].details["ipopt_status"] not in CONVERGED


def test_plan_and_reset(c_controller, python_controller):
    steps = [(np.zeros(6), np.array([0.03, -0.01, 0.1]))] * 3
    run_both(c_controller, python_controller, steps)
    c_plan, py_plan = c_controller.plan, python_controller.plan
    np.testing.assert_allclose(c_plan.u, py_plan.u, rtol=0, atol=TOLERANCE * U_MAX.max())
    np.testing.assert_allclose(c_plan.x, py_plan.x, rtol=0, atol=1e-9)
    problem = c_controller.internal.problem
    c_controller.reset()  # init again: a fresh closed loop with the same Ipopt problem
    assert c_controller.plan is None and c_controller.internal.problem == problem


ANGLE_MAX = CONFIG.constraints.angle_max
RATE_INPUT_MAX = statuses.ABSURD_RATE_FACTOR * CONFIG.constraints.rate_max
# (x, eta_d, the status that refuses them): each refusal of the RTI controller, at its
# threshold (the comparisons are strict), and where two apply, the first in its order.
REFUSED = [
    ([0, np.nan, 0, 0, 0, 0], [0, 0, 0], "NON_FINITE_STATE"),
    ([0, 0, 0, 0, 0, np.inf], [0, 0, 0], "NON_FINITE_STATE"),
    ([0] * 6, [0, 0, np.inf], "NON_FINITE_SETPOINT"),
    ([0] * 6, [ANGLE_MAX, 0, 0], "SETPOINT_OUT_OF_RANGE"),
    ([0] * 6, [0, -ANGLE_MAX, 0], "SETPOINT_OUT_OF_RANGE"),
    ([0] * 6, [0, np.nextafter(ANGLE_MAX, 1.0), 0], "SETPOINT_OUT_OF_RANGE"),
    ([0, 0, 0, RATE_INPUT_MAX, 0, 0], [0, 0, 0], "ABSURD_RATE"),
    ([0, 0, 0, 0, 0, -RATE_INPUT_MAX], [0, 0, 0], "ABSURD_RATE"),
    ([0, 0, 0, 0, RATE_INPUT_MAX, 0], [2 * ANGLE_MAX, 0, 0], "SETPOINT_OUT_OF_RANGE"),
]


def c_arrays(ffi, x, eta_d):
    return ffi.new("double[6]", [float(v) for v in x]), ffi.new("double[3]",
                                                                  [float(v) for v in eta_d])


@pytest.mark.parametrize("x, eta_d, refusal", REFUSED)
def test_refuses_what_the_rti_controller_refuses_and_so_does_python_ipopt(
        c_controller, python_controller, x, eta_d, refusal):
    """After a certified step: the bad input gets its status, u = 0, info says why, and the
    workspace is not touched (byte for byte), so the next valid step is the one it would have
    been. python-ipopt refuses the same input with the same status."""
    ffi, lib = c_controller.ffi, c_controller.lib
    step = getattr(lib, f"{NAME}_step")
    c_controller.reset()
    good_x, good_eta_d = np.zeros(6), np.array([0.02, -0.01, 0.05])
    assert c_controller.step(good_x, good_eta_d).status == statuses.CERTIFIED
    before = bytes(ffi.buffer(c_controller.workspace))
    bad_x, bad_eta_d = c_arrays(ffi, x, eta_d)
    u, info = ffi.new("double[3]", [1.0, 1.0, 1.0]), ffi.new(f"{NAME}_info *")
    assert step(c_controller.workspace, bad_x, bad_eta_d, u, info) == CODE[refusal]
    assert list(u) == [0.0, 0.0, 0.0]
    assert info.status == CODE[refusal] and info.nlp_solves == 0 and info.nlp_iterations == 0
    assert info.ipopt_status == codegen_ipopt.IPOPT_NOT_SOLVED
    assert np.isnan([info.eps, info.cost, info.max_margin]).all()
    assert bytes(ffi.buffer(c_controller.workspace)) == before
    assert input_status(CONFIG, np.array(x, float), np.array(eta_d, float)) == CODE[refusal]
    python_controller.reset()
    with pytest.raises(InputRefused, match=f"status {CODE[refusal]}"):
        python_controller.step(x, eta_d)
    # The next valid step continues the closed loop as if the bad call had not happened.
    after = c_controller.step(good_x, good_eta_d)
    c_controller.reset()
    c_controller.step(good_x, good_eta_d)
    expected = c_controller.step(good_x, good_eta_d)
    assert after.status == expected.status and np.array_equal(after.u, expected.u)
    assert after.details == expected.details


def test_just_inside_the_limits_is_accepted(c_controller, python_controller):
    """The largest set point and Euler rates below the thresholds are not refused (the
    comparisons are strict), in C and in python-ipopt."""
    inside = np.nextafter(ANGLE_MAX, 0.0)
    rate = np.nextafter(RATE_INPUT_MAX, 0.0)
    x, eta_d = np.array([0, 0, 0, rate, -rate, rate]), np.array([inside, -inside, 0.0])
    assert input_status(CONFIG, x, eta_d) == 0
    c_controller.reset()
    result = c_controller.step(x, eta_d)
    assert result.status >= 0 and np.all(np.abs(result.u) <= U_MAX)


def test_null_pointers_and_uninitialized_workspace(c_controller):
    """The RTI controller's order: the workspace (NULL, then never initialized) before the
    other pointers."""
    ffi, lib = c_controller.ffi, c_controller.lib
    x, eta_d = ffi.new("double[6]"), ffi.new("double[3]")
    u, info = ffi.new("double[3]", [1.0, 1.0, 1.0]), ffi.new(f"{NAME}_info *")
    step = getattr(lib, f"{NAME}_step")
    c_controller.reset()
    assert step(ffi.NULL, x, eta_d, u, info) == CODE["NULL_POINTER"]
    assert list(u) == [0.0, 0.0, 0.0] and info.status == CODE["NULL_POINTER"]
    for args in ((ffi.NULL, eta_d, u), (x, ffi.NULL, u), (x, eta_d, ffi.NULL)):
        assert step(c_controller.workspace, *args, info) == CODE["NULL_POINTER"]
    fresh = ffi.new(f"{NAME}_workspace *")  # zeroed, never initialized
    assert step(fresh, x, eta_d, u, info) == CODE["NOT_INITIALIZED"]
    assert step(fresh, ffi.NULL, eta_d, u, info) == CODE["NOT_INITIALIZED"]
    nan_x = ffi.new("double[6]", [float("nan")] * 6)
    assert step(fresh, nan_x, eta_d, u, info) == CODE["NOT_INITIALIZED"]
    getattr(lib, f"{NAME}_free")(fresh)  # harmless on a workspace never set up
    message = lambda code: ffi.string(getattr(lib, f"{NAME}_status_message")(code)).decode()
    for s in statuses.STATUSES + statuses.INPUT_ERRORS + (codegen_ipopt.SETUP_FAILED,):
        assert message(s.code) == s.message
    assert message(99) == "unknown status"


def test_the_workspace_is_an_opaque_block_that_holds_its_layout(c_controller):
    ffi = c_controller.ffi
    storage, layout = ffi.sizeof(f"{NAME}_workspace"), ffi.sizeof(f"{NAME}_workspace_layout")
    assert layout <= storage < layout + 64  # the estimate's padding, at most a few words
    assert ffi.alignof(f"{NAME}_workspace") == ffi.alignof("double")
    generated = codegen_ipopt.build(CONFIG, NAME)
    header = generated.files[f"{NAME}.h"]
    assert f"{NAME}_workspace_layout" not in header and "_internal.h" not in header
    (public,) = [s for s in generated.api.structs if s.name == f"{NAME}_workspace"]
    assert [f.name for f in public.fields] == ["storage"]


def test_the_public_headers_define_only_the_public_macros(generated):
    """As for the RTI backend: the NLP's dimensions, bounds and sparsity, CasADi's work sizes
    and Ipopt's options are in <name>_internal.h and <name>_data.c, not in what a user
    includes."""
    out, _ = generated
    assert leaks(out, NAME, IPOPT_PUBLIC) == {"internal macros in the public headers": [],
                                             "public macros missing": []}
    assert f"#define {NAME.upper()}_IPOPT_OPTIONS(" in (out / f"{NAME}_internal.h").read_text()
    assert ".jacobian_row = {" in (out / f"{NAME}_data.c").read_text()


def compile_controller(generated, folder, ipopt, *flags):
    """Write a generated controller into its own folder and compile each of its .c files
    (strict flags); the object files."""
    codegen_ipopt.write_files(folder, generated.files, [])
    objects = []
    for c_file in cbuild.sources(folder):
        obj = folder / (c_file.stem + ".o")
        cbuild.run_checked([*cbuild.compiler(), *cbuild.STRICT_FLAGS, "-O2", *flags,
                            *ipopt.flags[:1], f"-I{folder}", "-c", str(c_file), "-o",
                            str(obj)], f"compiling {c_file.name}")
        objects.append(str(obj))
    return objects


def test_two_controllers_link_into_one_library(tmp_path):
    """Every symbol is prefixed: two controllers (other names, another horizon), each in its
    own folder, link into one shared library and run side by side."""
    ipopt = system_ipopt()
    short = CONFIG.with_changes(horizon_steps=3)
    a, b = codegen_ipopt.build(CONFIG, "alpha"), codegen_ipopt.build(short, "beta")
    objects = [*compile_controller(a, tmp_path / "alpha", ipopt, "-fPIC"),
               *compile_controller(b, tmp_path / "beta", ipopt, "-fPIC")]
    shared = tmp_path / "libalpha_beta.so"
    cbuild.run_checked([*cbuild.compiler(), *cbuild.SHARED, *objects, "-o", str(shared),
                        *ipopt.flags[1:], "-lipopt", "-lm"], "linking both")
    library = cbuild.load(shared, a.cdef() + b.cdef())
    ffi, lib = library.ffi, library.lib
    x = ffi.new("double[6]", [0.01, 0, 0, 0, 0, 0])
    eta_d = ffi.new("double[3]")
    for n, horizon in (("alpha", 5), ("beta", 3)):
        ws, u, info = ffi.new(f"{n}_workspace *"), ffi.new("double[3]"), ffi.new(f"{n}_info *")
        assert getattr(lib, f"{n}_init")(ws) == 0
        assert getattr(lib, f"{n}_step")(ws, x, eta_d, u, info) == statuses.CERTIFIED
        layout = ffi.cast(f"{n}_workspace_layout *", ws)
        assert len(layout.plan_u) == 3 * horizon and u[0] < 0  # drives phi back to 0
        getattr(lib, f"{n}_free")(ws)


USER_PROGRAM = """
#include "paper_quad.h"

static paper_quad_workspace ws;

int main(void)
{
    const paper_quad_real x[6] = {0.01, 0.0, 0.0, 0.0, 0.0, 0.0};
    const paper_quad_real eta_d[3] = {0.0, 0.0, 0.0};
    paper_quad_real u[3];
    paper_quad_info info;
    int certified;
    if (paper_quad_init(&ws) != 0) {
        return 1;
    }
    certified = paper_quad_step(&ws, x, eta_d, u, &info) == PAPER_QUAD_STATUS_CERTIFIED;
    paper_quad_free(&ws);
    return certified && info.nlp_solves == 1 && info.nlp_iterations > 0 && u[0] < 0.0 ? 0 : 2;
}
"""


def test_a_program_that_includes_only_the_public_header_compiles_and_runs(tmp_path):
    """The user's rule: <name>.h alone declares everything a caller needs (the workspace as
    a block of storage, the info, the functions)."""
    ipopt = system_ipopt()
    objects = compile_controller(codegen_ipopt.build(CONFIG, NAME), tmp_path / "ctrl", ipopt)
    main_c = tmp_path / "main.c"
    main_c.write_text(USER_PROGRAM, encoding="utf-8")
    program = tmp_path / "main"
    cbuild.run_checked([*cbuild.compiler(), *cbuild.STRICT_FLAGS, f"-I{tmp_path / 'ctrl'}",
                        str(main_c), *objects, "-o", str(program), *ipopt.flags[1:],
                        "-lipopt", "-lm"], "the user's program")
    assert subprocess.run([str(program)]).returncode == 0


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
def test_cmake_builds_the_library_or_stops_with_a_clear_message(generated, tmp_path):
    out, _ = generated
    build = tmp_path / "build"
    done = subprocess.run(["cmake", "-S", str(out), "-B", str(build)], capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    done = subprocess.run(["cmake", "--build", str(build)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (build / f"lib{NAME}.a").is_file()
    # No Ipopt to be found: every search confined to a folder that does not exist.
    missing = subprocess.run(
        ["cmake", "-S", str(out), "-B", str(tmp_path / "missing"),
         "-DCMAKE_FIND_ROOT_PATH=/nonexistent", "-DCMAKE_FIND_ROOT_PATH_MODE_INCLUDE=ONLY",
         "-DCMAKE_FIND_ROOT_PATH_MODE_LIBRARY=ONLY"],
        capture_output=True, text=True, env={"PATH": "/usr/bin:/bin",
                                             "PKG_CONFIG_LIBDIR": "/nonexistent"})
    assert missing.returncode != 0
    assert "Ipopt was not found" in missing.stderr
    assert "coinor-libipopt-dev" in missing.stderr


def test_cli_generate_and_verify(tmp_path, capsys):
    assert main(["generate", str(PAPER_TOML), "-o", str(tmp_path), "--backend", "ipopt"]) == 0
    assert {p.name for p in tmp_path.iterdir()} == FILES
    assert main(["verify", str(PAPER_TOML), "--backend", "ipopt", "--samples", "20",
                 "--precision", "double"]) == 0
    out = capsys.readouterr().out
    assert "both 20" in out and "PASS" in out
    assert main(["verify", str(PAPER_TOML), "--backend", "ipopt", "--precision",
                 "float"]) == 2


def test_bench_replays_the_closed_loop(tmp_path):
    """A short bench: the C harness replays the cffi closed loop (same statuses) and the
    report prints the Table 2 comparison. The timing itself is not asserted."""
    results = bench(CONFIG, steps=20, ipopt_steps=5, work_dir=tmp_path)
    (r,) = results
    assert r.steps == 20 and r.certified == 20 and r.replay_matches
    assert len(r.python_ms) == 5 and r.ratio > 0
    assert np.all(r.c_ms > 0)
    text = report(results)
    assert "Table 2" in text and "54.000" in text and "ratio python-ipopt / C" in text
