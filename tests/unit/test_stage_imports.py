"""The pipeline runs one way: no stage of generator/ imports a later one (issue 10).

Order: the shared modules at the package's top (config, statuses, resources, entry_points,
backends: lazy entries only)
< design < reference (the numpy mirrors of c_runtime/) < problem < codegen < build
< controllers < simulation < verify < target < api (the Python API) < commands < cli.
Imports inside functions count too."""
import ast
from pathlib import Path

import attitude_nmpc

PACKAGE = Path(attitude_nmpc.__file__).resolve().parent
SHARED = {"config", "statuses", "resources", "entry_points", "backends", "__init__"}
STAGES = ("design", "reference", "problem", "codegen", "build", "controllers", "simulation",
          "verify", "target", "api", "commands", "cli")


def rank(module: str) -> int:
    """Stage rank of a dotted module path inside the package ("" is the package itself)."""
    head = module.split(".")[0] if module else "__init__"
    if head in SHARED:
        return 0
    assert head in STAGES, f"attitude_nmpc.{module} belongs to no stage"
    return 1 + STAGES.index(head)


def is_module(dotted: str) -> bool:
    path = PACKAGE.joinpath(*dotted.split(".")) if dotted else PACKAGE
    return path.with_suffix(".py").is_file() or path.is_dir()


def imported_modules(source: str, own: str) -> set[str]:
    """The package's modules (dotted, relative to the package) that the source of the
    module `own` (dotted, relative to the package) imports."""
    package = own.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            modules = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)] + (
                    [node.module] if node.module else [])
                module = ".".join(["attitude_nmpc", *base])
            else:
                module = node.module or ""
            modules = [f"{module}.{a.name}" for a in node.names]
        else:
            continue
        for name in modules:
            if name != "attitude_nmpc" and not name.startswith("attitude_nmpc."):
                continue
            inner = name.removeprefix("attitude_nmpc").lstrip(".")
            while inner and not is_module(inner):  # an attribute: its module
                inner = inner.rpartition(".")[0]
            found.add(inner)
    return found


def test_no_stage_imports_a_later_one():
    backwards = []
    sources = sorted(PACKAGE.rglob("*.py"))
    assert len(sources) > 40, "the package's modules were not found"
    for path in sources:
        own = ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        for module in imported_modules(path.read_text(), own):
            if rank(module) > rank(own):
                backwards.append(f"{own} imports {module}")
    assert backwards == []


def test_the_rule_sees_backward_imports():
    """The check itself, on sources that import a later stage, absolutely and relatively,
    at the top and inside a function."""
    source = ("from attitude_nmpc.simulation.plant import Plant\n"
              "from ..codegen import rti\n"
              "def f():\n    from .. import verify\n")
    found = imported_modules(source, "design.procedure")
    assert found == {"simulation.plant", "codegen.rti", "verify"}
    assert all(rank(m) > rank("design.procedure") for m in found)
    assert imported_modules("from attitude_nmpc import __version__", "cli") == {""}
