"""Worst-case stack of a function on the Cortex-M4F: its own frame plus the deepest chain of
callees, from what the compiler wrote and, for the functions it did not compile, from the
linked firmware's disassembly.

- The controller's functions: gcc's `-fstack-usage` files (.su: bytes per function) give the
  frames, and its `-fcallgraph-info=su` files (.ci, gcc >= 10, VCG text: one node per
  function and one edge per call site) give the callees.
- Functions from prebuilt libraries (newlib's sinf, libgcc, memset, ...) have neither: their
  frame is read off the firmware ELF's disassembly (`objdump -d`) as the sum of every stack
  decrement in the body (push, vpush, stmdb/vstmdb sp!, sub sp, #imm, str with [sp, #-n]!)
  without subtracting the pops, an upper bound whatever path runs; their callees are the
  targets of bl and of branches that leave the function (tail calls, counted as calls).

Refused, with a message: recursion (a cycle in the call graph), indirect calls (function
pointers: gcc's `__indirect_call` node, `blx <register>` in the disassembly), dynamic stack
frames that gcc cannot bound (VLAs, alloca) and any function found in neither source.
"""
from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path


class StackAnalysisError(RuntimeError):
    """The call tree has no static bound (recursion, indirect call, dynamic frame) or the
    inputs are missing or unreadable."""


@dataclass(frozen=True)
class FunctionFrame:
    name: str  # the function's name (a static one: its name in its file)
    frame: int  # bytes of its own frame
    callees: tuple[str, ...]  # keys of the functions it calls
    source: str  # "su" (gcc -fstack-usage) or "disassembly"


@dataclass(frozen=True)
class StackBound:
    root: str
    bytes: int  # worst-case stack of root, its own frame included
    path: tuple[str, ...]  # the deepest call chain, root first: function names
    keys: tuple[str, ...]  # the same chain: keys of `frames`
    frames: dict[str, FunctionFrame]  # every function of the call tree, by key


# ---- gcc's .su and .ci files ------------------------------------------------------------

_SU_LINE = re.compile(r"^(?P<location>.+:\d+:\d+):(?P<name>[^\t]+)\t(?P<bytes>\d+)\t"
                      r"(?P<kind>[a-z,]+)$")
_CI_NODE = re.compile(r'^node: \{ title: "(?P<title>[^"]+)" label: "(?P<label>[^"]*)"'
                      r'(?P<external> shape : ellipse)? \}$')
_CI_EDGE = re.compile(r'^edge: \{ sourcename: "(?P<source>[^"]+)" '
                      r'targetname: "(?P<target>[^"]+)"')
INDIRECT_CALL = "__indirect_call"


@dataclass(frozen=True)
class CompiledCalls:
    """What gcc wrote for the functions of one build folder."""

    frames: dict[str, FunctionFrame]  # keyed by call-graph title: the symbol name, or
    #                                   "file:name" for a static function
    builtins: frozenset[str]  # callees that are gcc builtins (memset, ...), which gcc may
    #                           have expanded inline: no call if the firmware lacks them


def read_stack_usage(objects_dir) -> CompiledCalls:
    """The functions compiled with -fstack-usage -fcallgraph-info=su into objects_dir."""
    objects_dir = Path(objects_dir)
    su_files = sorted(objects_dir.glob("*.su"))
    ci_files = sorted(objects_dir.glob("*.ci"))
    if not su_files or not ci_files:
        raise StackAnalysisError(f"no .su or .ci files in {objects_dir}: compile with "
                                 "-fstack-usage -fcallgraph-info=su (gcc >= 10)")
    frames_by_location: dict[str, tuple[int, str]] = {}
    for path in su_files:
        for line in path.read_text(encoding="utf-8").splitlines():
            m = _SU_LINE.match(line)
            if m is None:
                raise StackAnalysisError(f"{path}: unexpected line {line!r}")
            key = f"{m['location']}:{m['name']}"
            frames_by_location[key] = (int(m["bytes"]), m["kind"])

    defined: dict[str, str] = {}  # title -> "location:name"
    names: dict[str, str] = {}
    callees: dict[str, list[str]] = {}
    builtins = set()
    for path in ci_files:
        for line in path.read_text(encoding="utf-8").splitlines():
            node, edge = _CI_NODE.match(line), _CI_EDGE.match(line)
            if node and node["external"] and node["label"].startswith("__builtin_"):
                builtins.add(node["title"])
            elif node and not node["external"]:
                name, location = node["label"].split("\\n")[:2]
                defined[node["title"]] = f"{location}:{name}"
                names[node["title"]] = name
                callees.setdefault(node["title"], [])
            elif edge:
                callees.setdefault(edge["source"], []).append(edge["target"])

    frames = {}
    for title, su_key in defined.items():
        if su_key not in frames_by_location:
            raise StackAnalysisError(f"{names[title]} ({su_key}) is in the call graph but in "
                                     "no .su file")
        size, kind = frames_by_location[su_key]
        if kind == "dynamic":
            raise StackAnalysisError(f"{names[title]} ({su_key}) has a dynamic stack frame "
                                     "(a variable-length array or alloca): no static bound")
        frames[title] = FunctionFrame(names[title], size,
                                      tuple(dict.fromkeys(callees[title])), "su")
    return CompiledCalls(frames=frames, builtins=frozenset(builtins - set(frames)))


# ---- the disassembly of the linked firmware ---------------------------------------------

_FUNCTION_HEADER = re.compile(r"^(?P<address>[0-9a-f]+) <(?P<name>[^>]+)>:$")
_INSTRUCTION = re.compile(r"^\s*(?P<address>[0-9a-f]+):\s+(?P<mnemonic>\S+)\s*(?P<operands>.*)$")
_BRANCH_TARGET = re.compile(r"^(?P<address>[0-9a-f]+) <(?P<symbol>[^>+]+)(?:\+0x[0-9a-f]+)?>")
_REGISTER_RANGE = re.compile(r"([rsd])(\d+)-\1?(\d+)")


def _register_bytes(operands: str) -> int:
    """Bytes that a push/vpush/stmdb of the register list in `operands` stores."""
    inner = operands[operands.index("{") + 1:operands.index("}")]
    total = 0
    for item in (part.strip() for part in inner.split(",")):
        m = _REGISTER_RANGE.fullmatch(item)
        count = int(m[3]) - int(m[2]) + 1 if m else 1
        total += count * (8 if item.startswith("d") else 4)
    return total


def _stack_decrement(mnemonic: str, operands: str) -> int | None:
    """Bytes by which an instruction lowers sp (0 if it does not); None if by a register."""
    base = mnemonic.split(".")[0]
    ops = operands.split("@")[0].strip()
    if base in ("push", "vpush"):
        return _register_bytes(ops)
    if base in ("stmdb", "stmfd", "vstmdb") and ops.startswith("sp!"):
        return _register_bytes(ops)
    if base in ("sub", "subw", "subs") and re.match(r"sp,\s*(sp,\s*)?", ops):
        m = re.match(r"sp,\s*(?:sp,\s*)?#(\d+)", ops)
        return int(m[1]) if m else None
    m = re.search(r"\[sp, #-(\d+)\]!", ops)
    if base.startswith("str") and m:
        return int(m[1])
    return 0


def read_disassembly(objdump: str, elf) -> tuple[dict[str, FunctionFrame],
                                                 dict[str, str]]:
    """parse_disassembly of `objdump -d --no-show-raw-insn elf`."""
    try:
        done = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(elf)],
                              capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise StackAnalysisError(f"cannot disassemble {elf} with {objdump}: {exc}") from None
    return parse_disassembly(done.stdout)


_CONDITIONAL_BRANCH = re.compile(r"b(eq|ne|cs|cc|hs|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al)?")


def parse_disassembly(text: str) -> tuple[dict[str, FunctionFrame], dict[str, str]]:
    """Every function of a Thumb disassembly, keyed by symbol name, and the refusals (a
    function's indirect call or stack adjustment by a register), keyed by name, which
    worst_case_stack raises only for a function on the call tree."""
    blocks: list[tuple[int, str, list[tuple[str, str]]]] = []
    for line in text.splitlines():
        header = _FUNCTION_HEADER.match(line)
        if header:
            blocks.append((int(header["address"], 16), header["name"], []))
            continue
        insn = _INSTRUCTION.match(line)
        if insn and blocks:
            blocks[-1][2].append((insn["mnemonic"], insn["operands"]))
    starts = sorted((address, name) for address, name, _ in blocks)

    def function_at(address: int) -> str:
        lo, hi = 0, len(starts) - 1
        while lo < hi:  # the last start <= address
            mid = (lo + hi + 1) // 2
            if starts[mid][0] <= address:
                lo = mid
            else:
                hi = mid - 1
        return starts[lo][1]

    frames, refusals = {}, {}
    for _, name, instructions in blocks:
        frame, callees = 0, []
        for mnemonic, operands in instructions:
            base = mnemonic.split(".")[0]
            if mnemonic.startswith(".") or base == "nop":
                continue
            decrement = _stack_decrement(mnemonic, operands)
            if decrement is None:
                refusals[name] = f"{name} lowers sp by a register ({mnemonic} {operands})"
            else:
                frame += decrement
            if base == "blx" and not _BRANCH_TARGET.match(operands):
                refusals[name] = f"{name} makes an indirect call ({mnemonic} {operands})"
            if base in ("bl", "blx") or _CONDITIONAL_BRANCH.fullmatch(base):
                target = _BRANCH_TARGET.match(operands)
                if target:
                    callee = function_at(int(target["address"], 16))
                    if callee != name:
                        callees.append(callee)
        frames[name] = FunctionFrame(name, frame, tuple(dict.fromkeys(callees)), "disassembly")
    return frames, refusals


# ---- the bound --------------------------------------------------------------------------

def worst_case_stack(root: str, compiled: CompiledCalls, linked: dict[str, FunctionFrame],
                     refusals: dict[str, str] | None = None) -> StackBound:
    """The deepest stack of `root` over its call tree. Functions are looked up in
    `compiled` (the .su/.ci data) first, then in `linked` (the ELF's disassembly)."""
    refusals = refusals or {}
    used: dict[str, FunctionFrame] = {}
    depth: dict[str, tuple[int, tuple[str, ...]]] = {}

    def lookup(key: str, caller: str) -> FunctionFrame:
        if key in compiled.frames:
            return compiled.frames[key]
        if key in linked:
            if key in refusals:
                raise StackAnalysisError(f"no static stack bound for {root}: {refusals[key]} "
                                         f"(called from {caller})")
            return linked[key]
        if key in compiled.builtins:  # expanded inline: the firmware has no such function
            return FunctionFrame(key, 0, (), "inlined builtin")
        raise StackAnalysisError(f"no static stack bound for {root}: {caller} calls {key}, "
                                 "which is neither in the .su/.ci files nor in the firmware")

    def visit(key: str, chain: tuple[str, ...]) -> tuple[int, tuple[str, ...]]:
        if key in chain:
            cycle = " -> ".join(used[k].name for k in chain[chain.index(key):])
            raise StackAnalysisError(f"no static stack bound for {root}: recursion "
                                     f"{cycle} -> {used[key].name}")
        if key in depth:
            return depth[key]
        function = used[key]
        deepest, deepest_path = 0, ()
        for callee in function.callees:
            if callee == INDIRECT_CALL:
                raise StackAnalysisError(f"no static stack bound for {root}: {function.name} "
                                         "makes an indirect call (a function pointer)")
            if callee not in used:
                used[callee] = lookup(callee, function.name)
            size, path = visit(callee, chain + (key,))
            if size > deepest:
                deepest, deepest_path = size, path
        depth[key] = (function.frame + deepest, (key,) + deepest_path)
        return depth[key]

    used[root] = lookup(root, "the caller")
    total, path = visit(root, ())
    return StackBound(root=root, bytes=total, path=tuple(used[k].name for k in path),
                      keys=path, frames=dict(used))
