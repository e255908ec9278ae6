"""C declarations described once in Python, rendered twice: for the generated public header
(array sizes as the header's macros, with comments) and for cffi's cdef (the same types with
the sizes as numbers, which is what cffi's ABI mode needs). The cdef is never obtained by
parsing C: both texts come from the same description, so they cannot drift apart.
"""
from __future__ import annotations

import textwrap
from dataclasses import dataclass


def _comment(text: str, width: int = 94) -> str:
    lines = textwrap.wrap(text, width - 3)
    if len(lines) == 1:
        return f"/* {lines[0]} */"
    return "/*\n" + "\n".join(f" * {line}" for line in lines) + "\n */"


@dataclass(frozen=True)
class Dim:
    """An array dimension: the C expression the header uses, and its value."""

    expr: str
    value: int


@dataclass(frozen=True)
class Field:
    ctype: str
    name: str
    dims: tuple[Dim, ...] = ()
    doc: str = ""

    def declaration(self, numbers: bool) -> str:
        sizes = "".join(f"[{d.value if numbers else d.expr}]" for d in self.dims)
        return f"{self.ctype} {self.name}{sizes};"

    @property
    def elements(self) -> int:
        """Scalars in the field (1 for a scalar)."""
        count = 1
        for d in self.dims:
            count *= d.value
        return count


@dataclass(frozen=True)
class Struct:
    name: str
    doc: str
    fields: tuple[Field, ...]
    kind: str = "struct"  # or "union"

    def header(self) -> str:
        lines = [_comment(self.doc), f"typedef {self.kind} {{"]
        for f in self.fields:
            comment = f" /* {f.doc} */" if f.doc else ""
            lines.append(f"    {f.declaration(numbers=False)}{comment}")
        lines.append(f"}} {self.name};")
        return "\n".join(lines)

    def aligned_size(self, sizes: dict[str, int]) -> int:
        """sizeof of the struct for field types aligned to their size (int, float, double
        on the x86-64 and the Cortex-M ABIs): each field at the next multiple of its
        alignment, the total rounded up to the largest one."""
        offset, alignment = 0, 1
        for f in self.fields:
            size = sizes[f.ctype]
            offset = -(-offset // size) * size + size * f.elements
            alignment = max(alignment, size)
        return -(-offset // alignment) * alignment

    def cdef(self) -> str:
        body = "\n".join(f"    {f.declaration(numbers=True)}" for f in self.fields)
        return f"typedef {self.kind} {{\n{body}\n}} {self.name};"


@dataclass(frozen=True)
class Constant:
    """One member of a controller's constant data: its declaration and its C initializer."""

    field: Field
    initializer: str  # a C initializer of the field's type, e.g. "{0.1, 0.2, 0.3}"


@dataclass(frozen=True)
class ConstantData:
    """The configuration's data as one const object, described once: declared in
    <name>_internal.h (the struct and the extern object) and defined in <name>_data.c (its
    designated initializers, member by member, from the same Constants)."""

    type_name: str
    object_name: str
    doc: str
    members: tuple[Constant, ...]

    @property
    def struct(self) -> Struct:
        return Struct(self.type_name, self.doc, tuple(m.field for m in self.members))

    def header(self) -> str:
        return (f"{self.struct.header()}\n\n"
                f"/* The one definition, in {self.object_name}.c. */\n"
                f"extern const {self.type_name} {self.object_name};")

    def definition(self) -> str:
        members = ",\n".join(f"    .{m.field.name} = {m.initializer}" for m in self.members)
        return f"const {self.type_name} {self.object_name} = {{\n{members}\n}};"


@dataclass(frozen=True)
class EnumMember:
    name: str
    value: int
    doc: str


@dataclass(frozen=True)
class Enum:
    name: str
    doc: str
    members: tuple[EnumMember, ...]
    aliases: tuple[EnumMember, ...] = ()  # former names of members, after them

    def header(self) -> str:
        lines = [_comment(self.doc), "typedef enum {"]
        every = self.members + self.aliases
        for i, m in enumerate(every):
            comma = "," if i + 1 < len(every) else ""
            lines.append(f"    {m.name} = {m.value}{comma} /* {m.doc} */")
        lines.append(f"}} {self.name};")
        return "\n".join(lines)

    def cdef(self) -> str:
        members = ", ".join(f"{m.name} = {m.value}" for m in self.members + self.aliases)
        return f"typedef enum {{ {members} }} {self.name};"


@dataclass(frozen=True)
class Parameter:
    ctype: str  # e.g. "const paper_quad_real"
    name: str
    dims: tuple[Dim, ...] = ()  # array parameters, e.g. x[6]

    def declaration(self, numbers: bool) -> str:
        sizes = "".join(f"[{d.value if numbers else d.expr}]" for d in self.dims)
        pointer = self.ctype.endswith("*")
        return f"{self.ctype}{'' if pointer else ' '}{self.name}{sizes}"


@dataclass(frozen=True)
class Function:
    returns: str
    name: str
    parameters: tuple[Parameter, ...]
    doc: str  # comment lines above the prototype in the header

    def prototype(self, numbers: bool) -> str:
        params = ", ".join(p.declaration(numbers) for p in self.parameters) or "void"
        space = "" if self.returns.endswith("*") else " "
        return f"{self.returns}{space}{self.name}({params});"

    def header(self) -> str:
        doc = "\n".join(f" * {line}".rstrip() for line in self.doc.splitlines())
        return f"/*\n{doc}\n */\n{self.prototype(numbers=False)}"


@dataclass(frozen=True)
class Api:
    """The declarations of one generated library, in header order."""

    typedefs: tuple[tuple[str, str], ...]  # (C type, name), e.g. ("double", "paper_quad_real")
    enums: tuple[Enum, ...]
    structs: tuple[Struct, ...]
    functions: tuple[Function, ...]

    def cdef(self) -> str:
        parts = [f"typedef {ctype} {name};" for ctype, name in self.typedefs]
        parts += [e.cdef() for e in self.enums]
        parts += [s.cdef() for s in self.structs]
        parts += [f.prototype(numbers=True) for f in self.functions]
        return "\n".join(parts) + "\n"
