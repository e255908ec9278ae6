"""Typed C call wrappers of the CasADi model functions (`<name>_model_calls.h`).

CasADi's generated functions take `const real **arg, real **res` arrays; the controller's C
(c_runtime/rti/) calls them through `static inline` wrappers with one named, typed pointer per
input and output, built here from each casadi.Function's input and output names and sizes:

    static inline void model_rk4(const real *x, const real *u, real *x_next)

Outputs named <base>_0, <base>_1, ... (consecutive, from 0) become one array of pointers
`real *const <base>[count]`: the condensing kernels write their rows straight into the
workspace's QP storage through it. The wrapper of <prefix>_model_<f> is model_<f>.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from attitude_nmpc.codegen.casadi_c import CFunction

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_NUMBERED = re.compile(r"^(.*)_(\d+)$")
_RESERVED = {"arg", "res"}  # the wrapper's own locals


@dataclass(frozen=True)
class Argument:
    """One input, one output, or a group of numbered outputs (count > 0)."""

    name: str
    shape: str  # e.g. "6", "6x6" (row-major), "1x3" per pointer for a group
    first: int  # its index in CasADi's arg (inputs) or res (outputs) array
    count: int = 0  # 0: one pointer; else an array of count pointers

    @property
    def slots(self) -> list[tuple[int, str]]:
        """(index into arg/res, C expression of the pointer)."""
        if self.count == 0:
            return [(self.first, self.name)]
        return [(self.first + i, f"{self.name}[{i}]") for i in range(self.count)]


@dataclass(frozen=True)
class ModelCall:
    wrapper: str  # model_<f>
    function: str  # the CasADi C function, <prefix>_model_<f>
    inputs: tuple[Argument, ...]
    outputs: tuple[Argument, ...]

    def parameters(self, real: str) -> list[str]:
        """The wrapper's parameter declarations, inputs first."""
        return ([f"const {real} *{a.name}" for a in self.inputs]
                + [f"{real} *const {a.name}[{a.count}]" if a.count else f"{real} *{a.name}"
                   for a in self.outputs])


def _shape(rows: int, columns: int) -> str:
    return str(rows) if columns == 1 else f"{rows}x{columns}"


def _outputs(function) -> tuple[Argument, ...]:
    outputs: list[Argument] = []
    i = 0
    while i < function.n_out():
        name = function.name_out(i)
        shape = _shape(function.size1_out(i), function.size2_out(i))
        numbered = _NUMBERED.match(name)
        if numbered and numbered.group(2) == "0":
            base, count = numbered.group(1), 1
            while (i + count < function.n_out()
                   and function.name_out(i + count) == f"{base}_{count}"):
                count += 1
            outputs.append(Argument(base, shape, i, count))
            i += count
        else:
            outputs.append(Argument(name, shape, i))
            i += 1
    return tuple(outputs)


def model_calls(functions: list[CFunction], module_prefix: str) -> list[ModelCall]:
    """The wrappers of the functions (named <module_prefix><f>)."""
    calls = []
    for item in functions:
        if not item.name.startswith(module_prefix):
            raise ValueError(f"{item.name} does not start with {module_prefix}")
        f = item.function
        inputs = tuple(Argument(f.name_in(i), _shape(f.size1_in(i), f.size2_in(i)), i)
                       for i in range(f.n_in()))
        outputs = _outputs(f)
        names = [a.name for a in inputs + outputs]
        bad = [n for n in names if not _IDENTIFIER.match(n) or n in _RESERVED]
        if bad or len(set(names)) != len(names):
            raise ValueError(f"{item.name}: its input/output names {names} cannot all be C "
                             "parameter names")
        calls.append(ModelCall("model_" + item.name[len(module_prefix):], item.name,
                               inputs, outputs))
    return calls
