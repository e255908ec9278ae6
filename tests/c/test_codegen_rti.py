"""The generated C controller: the files, the quality gates (strict builds, symbols,
determinism, prefixing, single precision), the C API's answers to bad input, and the first
steps against python-rti. The closed-loop lockstep is in test_c_rti_lockstep.py."""
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc import statuses
from attitude_nmpc.codegen.casadi_c import (every_pointer_given, single_precision,
                                            small_angle_calls)
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.simulation.plant import euler_rates
from attitude_nmpc.resources import SHARED_FOLDER

from helpers.paths import PAPER_TOML
from helpers.public_headers import RTI_PUBLIC, leaks

NAME = "paper_quad"
OWN_FILES = {f"{NAME}.h", f"{NAME}_config.h", f"{NAME}_internal.h", f"{NAME}_data.c",
             f"{NAME}_model.c",
             f"{NAME}_model.h", f"{NAME}_model_calls.h", "nmpc_rt_config.h", "nmpc_rti_config.h",
             "CMakeLists.txt", "README.md"}
# Symbols no object of a generated controller may need: dynamic memory, stdio, process exit.
FORBIDDEN = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "sprintf", "snprintf",
             "vprintf", "vfprintf", "puts", "fputs", "putchar", "fputc", "putc", "fopen",
             "fclose", "fwrite", "fread", "fflush", "perror", "exit", "_exit", "_Exit", "abort",
             "atexit"}
DOUBLE_MATH = {"sin", "cos", "tan", "sincos", "sqrt", "fabs", "exp", "log", "pow", "atan2",
               "asin", "acos", "atan", "floor", "ceil", "fmod"}


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module")
def generated(config, tmp_path_factory):
    """The controller in both precisions, generated once for the module."""
    dirs = {}
    for precision in ("double", "float"):
        out = tmp_path_factory.mktemp(f"gen_{precision}")
        codegen_rti.generate(config, out, NAME, precision)
        dirs[precision] = out
    return dirs


@pytest.fixture(scope="module")
def objects(generated, tmp_path_factory):
    """Every .c file compiled alone with the strict flags, per precision."""
    built = {}
    for precision, source in generated.items():
        out = tmp_path_factory.mktemp(f"obj_{precision}")
        paths = []
        for c_file in cbuild.sources(source):
            obj = out / (c_file.stem + ".o")
            done = subprocess.run([*cbuild.compiler(), *cbuild.STRICT_FLAGS, "-O2",
                                   f"-I{source}", "-c", str(c_file), "-o", str(obj)],
                                  capture_output=True, text=True)
            assert done.returncode == 0, done.stderr  # any warning is an error (-Werror)
            assert done.stderr == ""
            paths.append(obj)
        built[precision] = paths
    return built


def symbols(obj, kind: str) -> set[str]:
    """nm -g: the undefined symbols (kind "U") or the defined external ones (kind "T")."""
    out = subprocess.run(["nm", "-g", str(obj)], capture_output=True, text=True,
                         check=True).stdout
    wanted = {"U"} if kind == "U" else set("TDBRCGSVW")
    return {parts[-1] for parts in (line.split() for line in out.splitlines())
            if len(parts) >= 2 and parts[-2] in wanted}


@pytest.fixture(scope="module")
def c_double(config, build_root):
    return CRtiController(config, "double", build_root=build_root)


# -- the files -----------------------------------------------------------------------------

def test_generate_writes_its_files_replaces_them_and_touches_nothing_else(config, tmp_path):
    out = tmp_path / "controller"
    out.mkdir()
    (out / "firmware_notes.txt").write_text("mine")
    (out / f"{NAME}.h").write_text("stale")
    written = codegen_rti.generate(config, out, NAME, "double")
    runtime = {p.name: p for p in codegen_rti.runtime_files()}
    # the QP runtime, the controller's C and the part the Ipopt backend shares, not the
    # other folders of c_runtime/
    assert {"qcqp.c", "nmpc_rt.h", "rti.h", "api.c", "ladder.c",
            "nmpc_controller.h"} <= set(runtime)
    assert {p.parent.name for p in runtime.values()} == {"qp", "rti", SHARED_FOLDER}
    assert {p.name for p in written} == OWN_FILES | set(runtime)
    assert {p.name for p in out.iterdir()} == OWN_FILES | set(runtime) | {"firmware_notes.txt"}
    assert (out / "firmware_notes.txt").read_text() == "mine"
    assert (out / f"{NAME}.h").read_text().startswith("/*")
    for name, source in runtime.items():  # a verbatim copy of the hand-written C
        assert (out / name).read_bytes() == source.read_bytes()


@pytest.mark.parametrize("precision", ["double", "float"])
def test_generating_twice_is_byte_identical(config, generated, tmp_path, precision):
    codegen_rti.generate(config, tmp_path, NAME, precision)
    first = generated[precision]
    names = sorted(p.name for p in first.iterdir())
    assert names == sorted(p.name for p in tmp_path.iterdir())
    for name in names:
        assert (tmp_path / name).read_bytes() == (first / name).read_bytes(), name


@pytest.mark.parametrize("name", ["Paper", "1quad", "quad-x", "", "qp", "linalg", "nmpc_rt",
                                  "rti"])
def test_invalid_names_are_refused(config, tmp_path, name):
    with pytest.raises(codegen_rti.GenerateError, match="invalid controller name"):
        codegen_rti.generate(config, tmp_path, name, "double")
    assert list(tmp_path.iterdir()) == []


def test_unknown_precision_and_unwritable_directory(config, tmp_path):
    with pytest.raises(codegen_rti.GenerateError, match="precision"):
        codegen_rti.generate(config, tmp_path, NAME, "half")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(codegen_rti.GenerateError, match="cannot create"):
        codegen_rti.generate(config, blocker / "sub", NAME, "double")


def test_constants_are_the_designs_numbers_exactly(config, generated):
    from attitude_nmpc.design.procedure import design
    d = design(config)
    text = (generated["double"] / f"{NAME}_config.h").read_text()
    internal = (generated["double"] / f"{NAME}_internal.h").read_text()
    # repr() literals parse back to the same doubles: the C uses python-rti's numbers.
    line = next(l for l in internal.splitlines() if l.startswith("#define PAPER_QUAD_EPS_MAX "))
    assert float(line.split()[-1]) == d.eps_max
    line = next(l for l in text.splitlines() if l.startswith("#define PAPER_QUAD_ANGLE_MAX "))
    assert float(line.split()[-1]) == config.constraints.angle_max
    assert "typedef double paper_quad_real;" in text
    assert "typedef float paper_quad_real;" in (generated["float"] / f"{NAME}_config.h").read_text()


def test_float_bounds_are_rounded_toward_zero():
    def single(text):  # the float the C compiler makes of a literal "...f"
        return float(np.float32(text[:-1]))
    assert single(codegen_rti.c_literal(17e-4, "float", toward_zero=True)) <= 17e-4
    assert single(codegen_rti.c_literal(17e-4, "float")) > 17e-4  # the nearest is above
    assert codegen_rti.c_literal(0.5, "float", toward_zero=True) == "5.0e-01f"  # exact
    assert codegen_rti.c_literal(17e-4, "double") == "0.0017"


def test_single_precision_rewrite_of_casadi_output():
    text = "a0=2.5000000000000000e+00;\n  a1=sin(a0)*1.e-3+cos(x)/sqrt(1.5) + fabs(y);\n" \
           "  casadi_fabs(z); int i=3; /* CasADi 3.8.2 */"
    assert single_precision(text) == (
        "a0=2.5000000000000000e+00f;\n  a1=sinf(a0)*1.e-3f+cosf(x)/sqrtf(1.5f) + fabsf(y);\n"
        "  casadi_fabs(z); int i=3; /* CasADi 3.8.2 */")


def test_small_angle_calls_replace_the_float_trigonometry():
    text = "#include <math.h>\n  a1=sinf(a0);\n  a2=cosf(a0)*fabsf(a3);\n"
    assert small_angle_calls(text) == (
        '#include <math.h>\n#include "small_angle_trig.h"\n  a1=small_angle_sinf(a0);\n'
        "  a2=small_angle_cosf(a0)*fabsf(a3);\n")
    assert small_angle_calls("#include <math.h>\n  a1=sqrtf(a0);\n") == (
        "#include <math.h>\n  a1=sqrtf(a0);\n")  # no trigonometry, no header
    with pytest.raises(RuntimeError, match="<math.h>"):
        small_angle_calls("  a1=sinf(a0);\n")


def test_casadi_s_null_tests_are_dropped():
    text = ("  a00=arg[0]? arg[0][3] : 0;\n  a01=arg[12]? arg[12][0] : 0;\n"
            "  if (res[0]!=0) res[0][5]=a01;\n  if (res[10]!=0) res[10][0]=a00;\n")
    assert every_pointer_given(text) == (
        "  a00=arg[0][3];\n  a01=arg[12][0];\n  res[0][5]=a01;\n  res[10][0]=a00;\n")
    # a test of another shape is left in place, and refused
    with pytest.raises(RuntimeError, match="tests its pointers"):
        every_pointer_given(text + "  a02=arg[1]? arg[2][0] : 0;\n")
    with pytest.raises(RuntimeError, match="tests its pointers"):
        every_pointer_given(text + "  if (res[1]!=0) casadi_copy(w, 3, res[1]);\n")


# -- quality gates on the objects ----------------------------------------------------------

@pytest.mark.parametrize("precision", ["double", "float"])
def test_no_dynamic_memory_stdio_or_exit(objects, precision):
    for obj in objects[precision]:
        assert not (symbols(obj, "U") & FORBIDDEN), obj.name


@pytest.mark.parametrize("precision", ["double", "float"])
def test_every_exported_symbol_is_prefixed(objects, precision):
    for obj in objects[precision]:
        for symbol in symbols(obj, "T"):
            assert symbol.startswith(f"{NAME}_"), (obj.name, symbol)


def test_float_build_calls_no_double_math(objects):
    # -Wdouble-promotion -Werror proves no implicit float -> double; the libm calls show that
    # every math function is the single-precision one (sinf, not sin; the host's gcc merges a
    # sinf and a cosf of the same angle into one sincosf call).
    single_trigonometry = {"sinf", "cosf", "sincosf"}
    needed = set().union(*(symbols(obj, "U") for obj in objects["float"]))
    assert not (needed & DOUBLE_MATH)
    assert {"sinf", "cosf"} <= needed or "sincosf" in needed
    double_needed = set().union(*(symbols(obj, "U") for obj in objects["double"]))
    assert not (double_needed & single_trigonometry)


# -- the C API -----------------------------------------------------------------------------

def test_status_codes_and_messages_are_those_of_statuses_py(c_double):
    lib = c_double.lib
    for s in statuses.STATUSES + statuses.INPUT_ERRORS:
        assert getattr(lib, f"PAPER_QUAD_STATUS_{s.c_name}") == s.code
        assert c_double.status_message(s.code) == s.message
    assert c_double.status_message(12345) == "unknown status"


def test_bad_input_is_refused_with_zero_torque_and_unchanged_workspace(c_double):
    ffi, lib = c_double.ffi, c_double.lib
    c_double.reset()
    x = ffi.new("paper_quad_real[6]", [0.01, 0.0, 0.1, 0.0, 0.0, 0.0])
    eta_d = ffi.new("paper_quad_real[3]", [0.02, 0.0, 0.0])
    u = ffi.new("paper_quad_real[3]", [9.0, 9.0, 9.0])
    info = ffi.new("paper_quad_info *")
    ws = c_double.workspace
    assert lib.paper_quad_step(ws, x, eta_d, u, info) == 0
    before = bytes(ffi.buffer(ws))
    cases = [
        (ffi.NULL, x, eta_d, lib.PAPER_QUAD_STATUS_NULL_POINTER),
        (ws, ffi.NULL, eta_d, lib.PAPER_QUAD_STATUS_NULL_POINTER),
        (ws, x, ffi.NULL, lib.PAPER_QUAD_STATUS_NULL_POINTER),
    ]
    for w, xx, ee, code in cases:
        u[0:3] = [9.0, 9.0, 9.0]
        assert lib.paper_quad_step(w, xx, ee, u, info) == code
        assert list(u) == [0.0, 0.0, 0.0] and info.status == code
    for bad in (math.nan, math.inf, -math.inf):
        x[4] = bad
        assert lib.paper_quad_step(ws, x, eta_d, u, info) == lib.PAPER_QUAD_STATUS_NON_FINITE_STATE
        x[4] = 0.0
        eta_d[1] = bad
        assert lib.paper_quad_feedback(ws, x, eta_d, u, ffi.NULL) == \
            lib.PAPER_QUAD_STATUS_NON_FINITE_SETPOINT
        eta_d[1] = 0.0
    assert lib.paper_quad_step(ws, x, eta_d, ffi.NULL, info) == lib.PAPER_QUAD_STATUS_NULL_POINTER
    assert bytes(ffi.buffer(ws)) == before
    fresh = ffi.new("paper_quad_workspace *")  # zeroed, like a static one never initialized
    assert lib.paper_quad_step(fresh, x, eta_d, u, info) == lib.PAPER_QUAD_STATUS_NOT_INITIALIZED
    assert lib.paper_quad_prepare(fresh) == lib.PAPER_QUAD_STATUS_NOT_INITIALIZED
    assert lib.paper_quad_init(ffi.NULL) == lib.PAPER_QUAD_STATUS_NULL_POINTER


def test_eta_dot_from_body_rates_is_W_inverse(c_double):
    ffi, lib = c_double.ffi, c_double.lib
    eta = ffi.new("paper_quad_real[3]", [0.05, -0.07, 1.3])
    omega = ffi.new("paper_quad_real[3]", [0.4, -1.1, 0.7])
    eta_dot = ffi.new("paper_quad_real[3]")
    lib.paper_quad_eta_dot_from_body_rates(eta, omega, eta_dot)
    expected = euler_rates(0.05, -0.07, (0.4, -1.1, 0.7))
    # Two double evaluations of the same formula (3): rounding only.
    np.testing.assert_allclose(list(eta_dot), expected, rtol=1e-14, atol=1e-15)


def test_split_prepare_feedback_equals_step(c_double):
    ffi, lib = c_double.ffi, c_double.lib
    other = ffi.new("paper_quad_workspace *")
    assert lib.paper_quad_init(other) == 0
    c_double.reset()
    x = np.array([0.01, -0.02, 0.1, 0.2, -0.1, 0.3])
    eta_d = np.array([0.03, 0.02, 0.2])
    u = ffi.new("paper_quad_real[3]")
    for _ in range(4):
        a = c_double.step(x, eta_d)
        assert lib.paper_quad_prepare(other) == 0
        status = lib.paper_quad_feedback(other, ffi.new("paper_quad_real[6]", list(x)),
                                         ffi.new("paper_quad_real[3]", list(eta_d)), u, ffi.NULL)
        assert status == a.status and list(u) == list(a.u)  # the same code: bit-identical
        x = x + 0.01 * np.array([x[3], x[4], x[5], 0.0, 0.0, 0.0])


# -- against python-rti --------------------------------------------------------------------

def test_first_steps_equal_python_rti(config, c_double):
    python = PythonRtiController(config)
    c_double.reset()
    x = np.array([0.01, -0.02, 0.1, 0.2, -0.1, 0.3])
    eta_d = np.array([0.03, 0.02, 0.2])
    u_max = np.array(config.constraints.torque_max)
    for _ in range(5):
        a, b = python.step(x, eta_d), c_double.step(x, eta_d)
        # The lockstep contract (verify/lockstep_rti.py explains the 1e-9 u_max): same operations in
        # double up to summation order.
        assert np.all(np.abs(a.u - b.u) <= 1e-9 * u_max)
        assert (a.status, a.solves) == (b.status, b.solves)
        assert a.details["qp_iterations"] == b.details["qp_iterations"]
        # NaN on both sides for a budget exit (the first step here: no plan checked)
        assert b.details["cost"] == pytest.approx(a.details["cost"], rel=1e-9, nan_ok=True)
        assert a.details["work"] == b.details["work"]
        x = np.asarray(python.model.rk4(x, a.u), dtype=float).ravel()


@pytest.mark.parametrize("precision", ["double", "float"])
def test_cdef_layout_is_the_compiled_layout(config, generated, tmp_path, precision):
    """cffi's ABI mode trusts the cdef: every offset and size must be the compiler's."""
    import cffi
    lay = codegen_rti.layout(config, NAME, precision)
    declarations = codegen_rti.api(lay)
    ffi = cffi.FFI()
    ffi.cdef(codegen_rti.cdef(config, NAME, precision))
    probe = ["#include <stddef.h>", "#include <stdio.h>", f'#include "{NAME}_internal.h"',
             "int main(void)", "{"]
    expected = []
    for struct in (*declarations.structs, codegen_rti.workspace_layout(lay)):
        probe.append(f'    printf("%lu\\n", (unsigned long)sizeof({struct.name}));')
        expected.append(ffi.sizeof(struct.name))
        for field in struct.fields:
            probe.append(f'    printf("%lu\\n", (unsigned long)offsetof({struct.name}, '
                         f'{field.name}));')
            expected.append(ffi.offsetof(struct.name, field.name))
    probe += ["    return 0;", "}"]
    source = tmp_path / "probe.c"
    source.write_text("\n".join(probe) + "\n")
    subprocess.run([*cbuild.compiler(), *cbuild.STRICT_FLAGS, f"-I{generated[precision]}",
                    str(source), "-o", str(tmp_path / "probe")], check=True)
    printed = subprocess.run([str(tmp_path / "probe")], capture_output=True, text=True,
                             check=True).stdout.split()
    assert [int(v) for v in printed] == expected
    # the opaque block is exactly the layout's size (computed in Python for the target)
    layout_size = ffi.sizeof(f"{NAME}_workspace_layout")
    assert layout_size == codegen_rti.workspace_bytes(lay) == ffi.sizeof(f"{NAME}_workspace")
    assert ffi.alignof(f"{NAME}_workspace_layout") == ffi.alignof(f"{NAME}_workspace")


@pytest.mark.parametrize("precision", ["double", "float"])
def test_a_program_that_includes_only_the_public_header_runs(generated, tmp_path, precision):
    """The rule for users: <name>.h alone (the workspace an opaque block) is enough."""
    source = generated[precision]
    program = Path(__file__).resolve().parent / "public" / "header_only.c"
    assert f'"{NAME}_internal.h"' not in (source / f"{NAME}.h").read_text()
    binary = tmp_path / "header_only"
    done = subprocess.run([*cbuild.compiler(), *cbuild.STRICT_FLAGS, "-O2", f"-I{source}",
                           f"-DCONTROLLER={NAME}", f"-DCONTROLLER_UPPER={NAME.upper()}",
                           str(program), *map(str, cbuild.sources(source)), "-o", str(binary),
                           "-lm"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    run = subprocess.run([str(binary)], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.endswith("OK\n"), run.stdout


@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_public_headers_define_only_the_public_macros(generated, precision):
    """<name>.h and <name>_config.h give a user program the API, the dimensions, the
    workspace's size and the limits; the controller's own macros (QP_ROW_END, SOLVER_STORAGE,
    KEPT_MULTIPLIER_MAX, ...) are in <name>_internal.h, which only its C includes."""
    found = leaks(generated[precision], NAME, RTI_PUBLIC)
    assert found == {"internal macros in the public headers": [],
                     "public macros missing": []}
    internal = (generated[precision] / f"{NAME}_internal.h").read_text()
    assert "#define PAPER_QUAD_QP_MAX_ITERATIONS " in internal


def test_the_configuration_arrays_are_defined_once(generated, objects):
    """u_max, the weights, the fallback law's accelerations, ...: one const object,
    <name>_data, defined by <name>_data.o alone and read by the other objects, and no C file
    that makes its own copy (a static const array of a configuration macro)."""
    for precision, paths in objects.items():
        defining = [p.name for p in paths if f"{NAME}_data" in symbols(p, "T")]
        assert defining == [f"{NAME}_data.o"]
        readers = {p.name for p in paths if f"{NAME}_data" in symbols(p, "U")}
        assert {"certificate.o", "condensing.o", "fallback_law.o", "feedback_qp.o",
                "ladder.o", "api.o"} <= readers
        for c_file in cbuild.sources(generated[precision]):
            text = c_file.read_text()
            assert not re.search(r"static const [^;]*= (NMPC_CONFIG\(|PAPER_QUAD_)", text), \
                c_file.name


def test_model_call_wrappers_follow_the_casadi_signatures():
    import casadi as ca
    from attitude_nmpc.codegen.casadi_c import CFunction
    from attitude_nmpc.codegen.model_calls import model_calls
    a, b = ca.SX.sym("a", 6, 3), ca.SX.sym("b", 2)
    numbered = ca.Function("f", [a, b], [a[0, :], a[1, :], b, 2 * b],
                           ["a", "b"], ["rows_0", "rows_1", "rows_2x", "c"])
    (call,) = model_calls([CFunction("pq_model_f", numbered)], "pq_model_")
    assert call.wrapper == "model_f" and call.function == "pq_model_f"
    assert [(x.name, x.shape, x.first, x.count) for x in call.outputs] == [
        ("rows", "1x3", 0, 2), ("rows_2x", "2", 2, 0), ("c", "2", 3, 0)]
    assert call.parameters("real") == ["const real *a", "const real *b",
                                       "real *const rows[2]", "real *rows_2x", "real *c"]
    assert [slot for x in call.outputs for slot in x.slots] == [
        (0, "rows[0]"), (1, "rows[1]"), (2, "rows_2x"), (3, "c")]
    clash = ca.Function("g", [b], [b], ["arg"], ["y"])  # "arg" is the wrapper's own array
    with pytest.raises(ValueError, match="C parameter names"):
        model_calls([CFunction("pq_model_g", clash)], "pq_model_")
