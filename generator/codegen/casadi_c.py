"""CasADi functions as C for a generated controller: one file pair <module>.c/.h.

casadi.CodeGenerator writes the functions; this module renames them (every exported symbol
starts with the module's prefix, CasADi's internal ones through its prefix option), makes
the outputs dense and row-major, and post-processes the text CasADi emits:

- single precision: CasADi prints double literals (`2.5000000000000000e+00`) and calls the
  double math functions (`sin`) even with casadi_real = float; both are rewritten
  (`2.5000000000000000e+00f`, `sinf`), so that the file compiles under -Wdouble-promotion
  -Werror and a Cortex-M4F build has no double-precision software calls;
- unused parameters: CasADi's function bodies and its `<f>_release(int mem)` do not use all
  of their parameters, which -Wextra reports; a `(void)` statement is inserted;
- small angles (float, on request): the sines and cosines call small_angle_sinf/cosf of the
  runtime header small_angle_trig.h (fdlibm's kernel polynomials inline within pi/4, sinf and
  cosf beyond), which the file then includes;
- every pointer given: CasADi tests each input and output pointer for null at each read
  (`arg[0]? arg[0][3] : 0`) and write (`if (res[0]!=0) res[0][3]=a1;`), so that a caller may
  skip an argument or a result; the controller's wrappers (model_calls.py) always pass them
  all, so the tests are dropped (`arg[0][3]`, `res[0][3]=a1;`): the same values, without the
  compare and branch per element.

Every rewrite is checked against the pattern it expects, so that a change in CasADi's output
fails loudly here instead of silently producing a file that is wrong or does not compile.
"""
from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

PRECISIONS = ("double", "float")

# The math functions of C99 <math.h> that CasADi's code generator can emit, with their
# single-precision forms.
_MATH_FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh",
                   "tanh", "asinh", "acosh", "atanh", "exp", "expm1", "log", "log1p", "log10",
                   "sqrt", "cbrt", "pow", "fabs", "floor", "ceil", "fmod", "fmin", "fmax",
                   "erf", "erfc", "hypot", "copysign", "round", "trunc")
_MATH_CALL = re.compile(r"\b(" + "|".join(_MATH_FUNCTIONS) + r")\(")
# A floating literal without suffix: digits with a point and/or an exponent.
_FLOAT_LITERAL = re.compile(
    r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
# CasADi's evaluation functions: static int casadi_f<k>(arg, res, iw, w, mem) {
_BODY_SIGNATURE = re.compile(
    r"^(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, "
    r"casadi_int\* iw, casadi_real\* w, int mem\) \{)$", re.MULTILINE)
_RELEASE_SIGNATURE = re.compile(r"^(void \w+_release\(int mem\) \{)$", re.MULTILINE)
SMALL_ANGLE_HEADER = "small_angle_trig.h"
_SINGLE_TRIGONOMETRY = re.compile(r"\b(sinf|cosf)\(")
_MATH_INCLUDE = "#include <math.h>\n"
# CasADi's null tests of its argument and result pointers: arg[i]? arg[i][j] : 0 and
# if (res[i]!=0) res[i][j]=...
_CHECKED_READ = re.compile(r"\barg\[(\d+)\]\? (arg\[\1\]\[\d+\]) : 0\b")
_CHECKED_WRITE = re.compile(r"^(\s*)if \(res\[(\d+)\]!=0\) (res\[\2\]\[\d+\]=)", re.MULTILINE)


@dataclass(frozen=True)
class CFunction:
    """A CasADi function to emit as C under `name`; its inputs and outputs are laid out dense
    and, for matrices, row-major (the C side indexes M[i * ncols + j] = M[i, j])."""

    name: str
    function: ca.Function


@dataclass(frozen=True)
class GeneratedModule:
    header: str  # <module>.h
    source: str  # <module>.c
    work: dict[str, dict[str, int]]  # per function: sz_arg, sz_res, sz_iw, sz_w


def dense_row_major(name: str, function: ca.Function) -> ca.Function:
    """The same function with dense inputs and outputs stored row-major (the transpose,
    column-major, is CasADi's storage), and with common subexpressions merged (ca.cse: the
    same operations on the same values, so the results are bit-identical and the code is
    shorter)."""
    inputs, arguments = [], []
    for i in range(function.n_in()):
        rows, columns = function.size1_in(i), function.size2_in(i)
        if columns > 1:  # stored row-major: the transpose of CasADi's column-major matrix
            symbol = ca.SX.sym(function.name_in(i), columns, rows)
            inputs.append(symbol)
            arguments.append(symbol.T)
        else:
            symbol = ca.SX.sym(function.name_in(i), function.sparsity_in(i))
            inputs.append(symbol)
            arguments.append(symbol)
    outputs = function(*arguments)
    if not isinstance(outputs, (list, tuple)):
        outputs = [outputs]
    laid_out = [ca.densify(out.T) if out.size2() > 1 else ca.densify(out) for out in outputs]
    return ca.Function(name, inputs, ca.cse(laid_out),
                       [function.name_in(i) for i in range(function.n_in())],
                       [function.name_out(i) for i in range(function.n_out())])


def single_precision(text: str) -> str:
    """float literals and float math calls (see the module docstring)."""
    text = _MATH_CALL.sub(lambda m: f"{m.group(1)}f(", text)
    return _FLOAT_LITERAL.sub(lambda m: f"{m.group(1)}f", text)


def _quiet_unused_parameters(text: str) -> str:
    text, bodies = _BODY_SIGNATURE.subn(r"\1\n  (void)iw; (void)w; (void)mem;", text)
    text, releases = _RELEASE_SIGNATURE.subn(r"\1\n  (void)mem;", text)
    if bodies == 0 or releases == 0:
        raise RuntimeError("casadi_c: CasADi's generated code no longer has the expected "
                           "function signatures; update generator/codegen/casadi_c.py")
    return text


def small_angle_calls(text: str) -> str:
    """Single-precision text whose sinf/cosf calls are small_angle_sinf/cosf, with the header
    that defines them included after <math.h>."""
    text, calls = _SINGLE_TRIGONOMETRY.subn(r"small_angle_\1(", text)
    if calls and text.count(_MATH_INCLUDE) != 1:
        raise RuntimeError("casadi_c: CasADi's generated code no longer includes <math.h> "
                           "once; update generator/codegen/casadi_c.py")
    if calls:
        text = text.replace(_MATH_INCLUDE, f'{_MATH_INCLUDE}#include "{SMALL_ANGLE_HEADER}"\n')
    return text


def every_pointer_given(text: str) -> str:
    """CasADi's text without its null tests of argument and result pointers (see the module
    docstring)."""
    text, reads = _CHECKED_READ.subn(r"\2", text)
    text, writes = _CHECKED_WRITE.subn(r"\1\3", text)
    if reads == 0 or writes == 0 or "]? " in text or "!=0)" in text:
        raise RuntimeError("casadi_c: CasADi's generated code no longer tests its pointers "
                           "as expected; update generator/codegen/casadi_c.py")
    return text


def generate_module(module: str, functions: list[CFunction], precision: str,
                    small_angles: bool = False) -> GeneratedModule:
    """C for `functions` (already named with their prefix), internal symbols prefixed with
    `<module>_`; in float with small_angles, the trigonometry of small_angle_calls.
    Deterministic: the same functions give the same text."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    real = "float" if precision == "float" else "double"
    generator = ca.CodeGenerator(f"{module}.c", {
        "with_header": True, "casadi_real": real, "casadi_int": "int",
        "prefix": f"{module}_", "with_export": False})
    work = {}
    for item in functions:
        f = dense_row_major(item.name, item.function)
        generator.add(f)
        work[item.name] = {"sz_arg": int(f.sz_arg()), "sz_res": int(f.sz_res()),
                           "sz_iw": int(f.sz_iw()), "sz_w": int(f.sz_w())}
    with tempfile.TemporaryDirectory(prefix="attitude_nmpc_casadi_") as tmp:
        generator.generate(tmp + "/")
        source = (Path(tmp) / f"{module}.c").read_text(encoding="utf-8")
        header = (Path(tmp) / f"{module}.h").read_text(encoding="utf-8")
    source = every_pointer_given(_quiet_unused_parameters(source))
    if precision == "float":
        source = single_precision(source)  # the header has no literal and no call
        if small_angles:
            source = small_angle_calls(source)
    return GeneratedModule(header=header, source=source, work=work)
